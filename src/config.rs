//! The planning config's `[scenario]`, `[optimizer]` and `[output]` tables as serde types:
//! unknown keys are errors (`deny_unknown_fields`), every value is checked once, here, and
//! an error carries the location of the bad field (`serde_path_to_error`). The `[robot]`
//! table is the robot schema's (`robot::RobotSpec`) and is only passed over here.
//!
//! Only the fields given are kept (`None` otherwise): the defaults, some of which depend on
//! the robot, are the Python front's (`fbswarm.config.Config`).
use std::fmt;

use serde::de::{self, Deserializer, IgnoredAny, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use crate::error::{Error, Key, Loc, Result};

/// Steps of a rollout at most, and local-solve starts at most.
pub const MAX_STEPS: usize = crate::problem::MAX_STEPS;
pub const MAX_STARTS: usize = 1000;
/// SQP iterations at most of each full local solve (`[optimizer] local_iter`).
pub const MAX_LOCAL_ITER: usize = 100_000;

/// A finite real number; a bool is not one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Real(pub f64);

/// A non-negative integer; a bool or a float is not one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Count(pub u64);

/// true or false, and nothing else that might read as one (a string, a number).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Flag(pub bool);

struct FlagVisitor;

impl Visitor<'_> for FlagVisitor {
    type Value = Flag;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("true or false")
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> std::result::Result<Flag, E> {
        Ok(Flag(v))
    }
}

impl<'de> Deserialize<'de> for Flag {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Flag, D::Error> {
        d.deserialize_any(FlagVisitor)
    }
}

impl Serialize for Flag {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_bool(self.0)
    }
}

struct RealVisitor;

impl Visitor<'_> for RealVisitor {
    type Value = Real;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<Real, E> {
        if v.is_finite() {
            Ok(Real(v))
        } else {
            Err(E::custom(format!("must be finite, got {v}")))
        }
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<Real, E> {
        Ok(Real(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<Real, E> {
        Ok(Real(v as f64))
    }
}

impl<'de> Deserialize<'de> for Real {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Real, D::Error> {
        d.deserialize_any(RealVisitor)
    }
}

impl Serialize for Real {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_f64(self.0)
    }
}

struct CountVisitor;

impl Visitor<'_> for CountVisitor {
    type Value = Count;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an integer >= 0")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<Count, E> {
        u64::try_from(v)
            .map(Count)
            .map_err(|_| E::custom(format!("must be at least 0, got {v}")))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<Count, E> {
        Ok(Count(v))
    }
}

impl<'de> Deserialize<'de> for Count {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Count, D::Error> {
        d.deserialize_any(CountVisitor)
    }
}

impl Serialize for Count {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_u64(self.0)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ProblemName {
    Paper,
    Joint,
    Cartesian,
}

/// What the planner minimises about the base ([`crate::disturbance::Objective`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectiveName {
    Final,
    Peak,
    Integral,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FamilyName {
    Joint,
    Paper,
    Spline,
}

/// The swarm methods and `local` (a multi-start local solve without the swarm).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MethodName {
    Pso,
    Qpso,
    Iqpso,
    Sapso,
    Local,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum InitName {
    Uniform,
    Paper,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundaryName {
    Clip,
    Reflect,
}

/// An end-effector target pose: position (m) and its attitude as `quat` (a unit quaternion,
/// scalar first) or `rotation` (a unit quaternion or a 3×3 rotation matrix, rows).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    pub position: Vec<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quat: Option<Vec<Real>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<Rotation>,
}

/// A target attitude: a unit quaternion (4 numbers, scalar first) or a rotation matrix (3
/// rows of 3).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Rotation {
    Quat(Vec<Real>),
    Matrix(Vec<Vec<Real>>),
}

/// Fitness weights (each >= 0); those not given keep the problem's defaults.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WeightsTable {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attitude: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ee_position: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ee_attitude: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clearance: Option<Real>,
}

#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub problem: Option<ProblemName>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub family: Option<FamilyName>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta0: Option<Vec<Real>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thetaf: Option<Vec<Real>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tf: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shape_terms: Option<Count>,
    /// Segments of the spline family.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segments: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounds: Option<Vec<Vec<Real>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<Target>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weights: Option<WeightsTable>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub objective: Option<ObjectiveName>,
    /// Degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_rotation: Option<Real>,
    /// Degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_rotation: Option<Real>,
    /// Metres (0: none held).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clearance: Option<Real>,
}

#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Optimizer {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<MethodName>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub popsize: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub maxiter: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init: Option<InitName>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boundary: Option<BoundaryName>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refine: Option<Flag>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub starts: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub local_iter: Option<Count>,
    /// The method's parameters, checked by the swarm when the run is built.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub options: Option<serde_json::Map<String, serde_json::Value>>,
}

#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dir: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plots: Option<Flag>,
    /// Also retime the plan's path to its minimum-time law and save that motion beside it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fastest: Option<Flag>,
    /// Also write the plan's HTML report (report.html).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report: Option<Flag>,
}

/// A planning config (the tables of the file).
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlanConfig {
    /// The robot schema's table, validated by `robot::RobotSpec`, not here.
    #[serde(default, skip_serializing)]
    pub robot: Option<IgnoredAny>,
    #[serde(default)]
    pub scenario: Scenario,
    #[serde(default)]
    pub optimizer: Optimizer,
    #[serde(default)]
    pub output: Output,
}

fn check(ok: bool, loc: &[&str], message: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(
            Loc(loc.iter().map(|k| Key::Field(k.to_string())).collect()),
            message(),
        ))
    }
}

impl PlanConfig {
    /// Reads the config from any serde source (a Python dict, TOML, JSON), naming the field
    /// of the first error, and checks the value ranges.
    pub fn from_deserializer<'de, D: Deserializer<'de>>(d: D) -> Result<PlanConfig>
    where
        D::Error: fmt::Display,
    {
        let cfg: PlanConfig = serde_path_to_error::deserialize(d).map_err(path_error)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The ranges the types do not express.
    pub fn validate(&self) -> Result<()> {
        let sc = &self.scenario;
        if let Some(Real(tf)) = sc.tf {
            check(tf > 0.0, &["scenario", "tf"], || {
                format!("must be positive, got {tf:?}")
            })?;
        }
        if let Some(Count(k)) = sc.shape_terms {
            let max = crate::trajectory::MAX_SHAPE_TERMS as u64;
            check(k <= max, &["scenario", "shape_terms"], || {
                format!("must be at most {max}, got {k}")
            })?;
        }
        if let Some(Count(m)) = sc.segments {
            use crate::trajectory::spline::{MAX_SEGMENTS, MIN_SEGMENTS};
            check(
                (MIN_SEGMENTS as u64..=MAX_SEGMENTS as u64).contains(&m),
                &["scenario", "segments"],
                || format!("must be from {MIN_SEGMENTS} to {MAX_SEGMENTS}, got {m}"),
            )?;
            check(
                sc.family == Some(FamilyName::Spline),
                &["scenario", "segments"],
                || {
                    "only the spline family has segments; give family = \"spline\" or leave segments out".into()
                },
            )?;
        }
        if let Some(Count(s)) = sc.steps {
            check(
                (1..=MAX_STEPS as u64).contains(&s),
                &["scenario", "steps"],
                || format!("must be from 1 to {MAX_STEPS}, got {s}"),
            )?;
        }
        let lengths = |loc: Loc, v: &[Real], n: usize| -> Result<()> {
            if v.len() == n {
                Ok(())
            } else {
                Err(Error::invalid(
                    loc,
                    format!("needs {n} values, got {}", v.len()),
                ))
            }
        };
        for (i, pair) in sc.bounds.iter().flatten().enumerate() {
            let loc = Loc(vec![
                Key::Field("scenario".into()),
                Key::Field("bounds".into()),
                Key::Index(i),
            ]);
            lengths(loc, pair, 2)?;
        }
        if let Some(t) = &sc.target {
            lengths(Loc::parse("scenario.target.position"), &t.position, 3)?;
            match (&t.quat, &t.rotation) {
                (Some(q), None) => lengths(Loc::parse("scenario.target.quat"), q, 4)?,
                (None, Some(Rotation::Quat(q))) => {
                    lengths(Loc::parse("scenario.target.rotation"), q, 4)?
                }
                (None, Some(Rotation::Matrix(rows))) => {
                    if rows.len() != 3 || rows.iter().any(|r| r.len() != 3) {
                        return Err(Error::invalid(
                            Loc::parse("scenario.target.rotation"),
                            "needs a unit quaternion (4 numbers) or 3 rows of 3 numbers",
                        ));
                    }
                }
                (Some(_), Some(_)) => {
                    return Err(Error::invalid(
                        Loc::parse("scenario.target"),
                        "give quat or rotation, not both",
                    ))
                }
                (None, None) => {
                    return Err(Error::invalid(
                        Loc::parse("scenario.target"),
                        "needs quat or rotation (a unit quaternion or a 3×3 rotation matrix)",
                    ))
                }
            }
        }
        if let Some(w) = &sc.weights {
            for (name, v) in [
                ("attitude", w.attitude),
                ("position", w.position),
                ("velocity", w.velocity),
                ("acceleration", w.acceleration),
                ("ee_position", w.ee_position),
                ("ee_attitude", w.ee_attitude),
                ("path", w.path),
            ] {
                if let Some(Real(v)) = v {
                    check(v >= 0.0, &["scenario", "weights", name], || {
                        format!("must be >= 0, got {v:?}")
                    })?;
                }
            }
        }
        if let Some(Real(f)) = sc.final_rotation {
            check(
                (0.0..=180.0).contains(&f),
                &["scenario", "final_rotation"],
                || format!("must be from 0 to 180 degrees, got {f:?}"),
            )?;
        }
        if let Some(Real(m)) = sc.max_rotation {
            check(m > 0.0 && m <= 180.0, &["scenario", "max_rotation"], || {
                format!("must be above 0 and at most 180 degrees, got {m:?}")
            })?;
            let f = sc.final_rotation.map_or(
                crate::disturbance::DEFAULT_FINAL_ROTATION.to_degrees(),
                |r| r.0,
            );
            let holds_final = !matches!(sc.objective, None | Some(ObjectiveName::Final));
            check(
                !holds_final || m >= f,
                &["scenario", "max_rotation"],
                || {
                    let (fd, md) = crate::error::round_both(f, m);
                    format!("must be at least final_rotation ({fd} degrees), got {md}")
                },
            )?;
        }
        if let Some(Real(c)) = sc.clearance {
            let max = crate::constraints::clearance::MAX_MARGIN;
            check((0.0..=max).contains(&c), &["scenario", "clearance"], || {
                format!("must be a distance from 0 to {max} m (0: not held), got {c:?}")
            })?;
        }
        let op = &self.optimizer;
        // The swarm's budget is checked by the swarm's own options builder (its method
        // parameters only when the run is built: the method may still change then).
        let mut swarm = crate::swarm::SwarmOptions::default();
        if let Some(Count(p)) = op.popsize {
            swarm = swarm.popsize(p);
        }
        if let Some(Count(m)) = op.maxiter {
            swarm = swarm.maxiter(m);
        }
        swarm.options().map_err(|e| e.within("optimizer"))?;
        if let Some(Count(s)) = op.starts {
            check(
                (1..=MAX_STARTS as u64).contains(&s),
                &["optimizer", "starts"],
                || format!("must be from 1 to {MAX_STARTS}, got {s}"),
            )?;
        }
        if let Some(Count(m)) = op.local_iter {
            check(
                (1..=MAX_LOCAL_ITER as u64).contains(&m),
                &["optimizer", "local_iter"],
                || format!("must be from 1 to {MAX_LOCAL_ITER}, got {m}"),
            )?;
        }
        if let Some(dir) = &self.output.dir {
            check(!dir.is_empty(), &["output", "dir"], || {
                "expected a folder name".into()
            })?;
        }
        Ok(())
    }
}

/// A serde error with its path as a located error. An unknown key is located at the key
/// itself (`scenario.weights.speed`), not at its table.
pub fn path_error<E: fmt::Display>(err: serde_path_to_error::Error<E>) -> Error {
    let path = err.path().to_string();
    let message = err.into_inner().to_string();
    let message = message.lines().next().unwrap_or("").to_string();
    let mut loc = if path == "." {
        Loc::default()
    } else {
        Loc::parse(&path)
    };
    if let Some(rest) = message.strip_prefix("unknown field `") {
        if let Some(end) = rest.find('`') {
            // Some deserializers have the key in the path already, some not.
            let key = Key::Field(rest[..end].to_string());
            if loc.0.last() != Some(&key) {
                loc.0.push(key);
            }
            let expected = rest[end + 1..].trim_start_matches(", ");
            return Error::invalid(loc, format!("unknown key; {expected}"));
        }
    }
    Error::invalid(loc, message)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<PlanConfig> {
        let de = toml::Deserializer::parse(text).unwrap();
        PlanConfig::from_deserializer(de)
    }

    fn loc_of(text: &str) -> String {
        match parse(text) {
            Err(Error::Invalid { loc, .. }) => loc.to_string(),
            other => panic!("expected an error for {text:?}, got {other:?}"),
        }
    }

    #[test]
    fn every_bad_field_is_named_by_its_path() {
        assert_eq!(loc_of("[scenario]\ntf = -1"), "scenario.tf");
        assert_eq!(
            loc_of("[scenario]\ntheta0 = [0, 1, true]"),
            "scenario.theta0[2]"
        );
        assert_eq!(loc_of("[scenario]\ntf = nan"), "scenario.tf");
        assert_eq!(
            loc_of("[scenario.weights]\nspeed = 1"),
            "scenario.weights.speed"
        );
        assert_eq!(loc_of("[extra]\na = 1"), "extra");
        assert_eq!(loc_of("[optimizer]\nseed = 1.5"), "optimizer.seed");
        assert_eq!(loc_of("[output]\nplots = \"yes\""), "output.plots");
        assert_eq!(loc_of("[output]\nfastest = 1"), "output.fastest");
        assert_eq!(loc_of("[output]\nreport = \"yes\""), "output.report");
        assert_eq!(loc_of("[optimizer]\nrefine = 1"), "optimizer.refine");
        assert_eq!(loc_of("[optimizer]\npopsize = 1"), "optimizer.popsize");
        assert_eq!(loc_of("[optimizer]\nmethod = \"ga\""), "optimizer.method");
        assert_eq!(
            loc_of("[scenario.target]\nposition = [0, 0, 1]"),
            "scenario.target"
        );
        assert_eq!(
            loc_of("[scenario]\nbounds = [[0, 1, 2]]"),
            "scenario.bounds[0]"
        );
        assert_eq!(
            loc_of("[scenario]\nobjective = \"mean\""),
            "scenario.objective"
        );
        assert_eq!(
            loc_of("[scenario]\nfinal_rotation = -1"),
            "scenario.final_rotation"
        );
        assert_eq!(
            loc_of("[scenario]\nmax_rotation = -1"),
            "scenario.max_rotation"
        );
        assert_eq!(
            loc_of("[scenario]\nobjective = \"peak\"\nfinal_rotation = 2\nmax_rotation = 1"),
            "scenario.max_rotation"
        );
    }

    #[test]
    fn a_valid_config_keeps_only_what_it_gives() {
        let c = parse("[scenario]\ntf = 10\nproblem = \"joint\"\n[optimizer]\nseed = 3").unwrap();
        assert_eq!(c.scenario.tf, Some(Real(10.0)));
        assert_eq!(c.optimizer.seed, Some(Count(3)));
        assert_eq!(c.scenario.theta0, None);
        assert_eq!(
            serde_json::to_value(&c).unwrap(),
            serde_json::json!({"scenario": {"problem": "joint", "tf": 10.0},
                               "optimizer": {"seed": 3}, "output": {}})
        );
    }
}
