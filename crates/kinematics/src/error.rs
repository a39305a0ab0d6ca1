use thiserror::Error;

/// Every way a kinematics call can refuse its input. Messages are one line and name the problem.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KinError {
    /// A configuration value (robot, tank) is unknown, malformed or impossible.
    #[error("{0}")]
    Params(String),
    /// An input value is NaN or infinite.
    #[error("{what} {index} is not a finite number ({value})")]
    NonFinite {
        what: &'static str,
        /// 1-based position in the input.
        index: usize,
        value: f64,
    },
    /// A joint angle lies beyond the joint limit.
    #[error("{name} = {value_deg:.6}° is beyond the joint limit of ±{limit_deg}°")]
    AngleLimit {
        name: String,
        value_deg: f64,
        limit_deg: f64,
    },
    /// The cables of a joint ask for an angle beyond the joint limits: no reachable pose gives them.
    #[error("the cables of joint {joint} need {name} = {value_deg:.3}°, beyond the joint limit of ±{limit_deg}°: no reachable pose produces them")]
    OutOfReach {
        joint: usize,
        name: String,
        value_deg: f64,
        limit_deg: f64,
    },
    /// The three cables of a joint are inconsistent: no pose gives all three lengths.
    #[error("the cables of joint {joint} are inconsistent: the best pose misses them by {residual_mm:.6} mm (tolerance {tolerance_mm} mm), so no pose produces them")]
    Inconsistent {
        joint: usize,
        residual_mm: f64,
        tolerance_mm: f64,
    },
    /// A geometric construction has no unique answer (collinear points, zero radius, …).
    #[error("{0}")]
    Degenerate(String),
}
