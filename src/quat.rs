//! Attitude quaternions: Q = (η, q1, q2, q3), scalar first, Hamilton product; R(Q) maps
//! base-frame vectors to the inertial frame (eq 2).
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector4};

/// A quaternion from its scalar-first components.
pub fn from_array(q: [f64; 4]) -> Quaternion<f64> {
    Quaternion::new(q[0], q[1], q[2], q[3])
}

/// Scalar-first components.
pub fn to_array(q: &Quaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// exp of the pure quaternion (0, v): (cos|v|, sin|v| v/|v|).
#[inline]
pub fn exp_pure(v: &Vector3<f64>) -> Quaternion<f64> {
    let a = v.norm();
    // sin(a)/a to full precision near zero.
    let sinc = if a < 1e-4 {
        1.0 - a * a / 6.0 + a.powi(4) / 120.0
    } else {
        a.sin() / a
    };
    Quaternion::from_parts(a.cos(), v * sinc)
}

/// R(Q) for a quaternion of (near) unit norm.
#[inline]
pub fn rotation(q: &Quaternion<f64>) -> Matrix3<f64> {
    UnitQuaternion::new_unchecked(*q)
        .to_rotation_matrix()
        .into_inner()
}

/// The unit quaternion of a rotation matrix, with the sign chosen to lie on the same side as
/// `near` (so a recorded quaternion history is continuous).
pub fn from_rotation(r: &Matrix3<f64>, near: &Quaternion<f64>) -> Quaternion<f64> {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    let q = UnitQuaternion::from_rotation_matrix(&rot).into_inner();
    if q.coords.dot(&near.coords) < 0.0 {
        -q
    } else {
        q
    }
}

/// Eq 4: the attitude error δQ = Q0⁻¹ ⊗ Qf; returns (δη, δq). For unit quaternions
/// δη = η0 ηf + q0ᵀ qf and δq = η0 qf − ηf q0 − q0 × qf.
pub fn attitude_error(q0: &Quaternion<f64>, qf: &Quaternion<f64>) -> (f64, Vector3<f64>) {
    let d = q0.conjugate() * qf;
    (d.w, d.imag())
}

/// ‖δq_b‖ of eq 4.
pub fn attitude_error_norm(q0: &Quaternion<f64>, qf: &Quaternion<f64>) -> f64 {
    attitude_error(q0, qf).1.norm()
}

/// The rotation angle (rad, in [0, π]) between two attitudes.
pub fn rotation_angle(q0: &Quaternion<f64>, qf: &Quaternion<f64>) -> f64 {
    let (eta, v) = attitude_error(q0, qf);
    2.0 * v.norm().atan2(eta.abs())
}

pub fn norm(q: &Quaternion<f64>) -> f64 {
    Vector4::new(q.w, q.i, q.j, q.k).norm()
}

/// The right Jacobian of the rotation exponential: Exp(φ + δ) ≈ Exp(φ) · Exp(J_r(φ) δ), with
/// Exp(φ) the rotation by |φ| about φ/|φ|:
/// J_r = E − (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×², θ = |φ| (series near 0).
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = phi.norm_squared();
    let (c1, c2) = if t2 < 1e-8 {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    let k = phi.cross_matrix();
    Matrix3::identity() - k * c1 + k * k * c2
}

/// The inverse of [`right_jacobian`]: Log(Exp(φ) · Exp(δ)) ≈ φ + J_r⁻¹(φ) δ,
/// J_r⁻¹ = E + ½ [φ]× + (1/θ² − (1 + cos θ)/(2θ sin θ)) [φ]×², θ = |φ| < π (series near 0).
pub fn right_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = phi.norm_squared();
    let c2 = if t2 < 1e-6 {
        1.0 / 12.0 + t2 / 720.0
    } else {
        let t = t2.sqrt();
        1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    let k = phi.cross_matrix();
    Matrix3::identity() + k * 0.5 + k * k * c2
}
