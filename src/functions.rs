//! Test functions of Table 2.
