//! Ipopt's return status as a Rust enum.
use crate::sys::ApplicationReturnStatus as S;

/// The `ApplicationReturnStatus` of an Ipopt solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    SolveSucceeded,
    SolvedToAcceptableLevel,
    InfeasibleProblemDetected,
    SearchDirectionBecomesTooSmall,
    DivergingIterates,
    UserRequestedStop,
    FeasiblePointFound,
    MaximumIterationsExceeded,
    RestorationFailed,
    ErrorInStepComputation,
    MaximumCpuTimeExceeded,
    NotEnoughDegreesOfFreedom,
    InvalidProblemDefinition,
    InvalidOption,
    InvalidNumberDetected,
    UnrecoverableException,
    NonIpoptExceptionThrown,
    InsufficientMemory,
    /// Ipopt 3.14's `max_wall_time` was reached.
    MaximumWallTimeExceeded,
    InternalError,
}

impl Status {
    /// Ipopt's integer status; one this wrapper does not know is
    /// [`Status::InternalError`].
    pub(crate) fn from_raw(s: S::Type) -> Self {
        /// `Maximum_WallTime_Exceeded` (Ipopt 3.14 only, so not in 3.11's
        /// header).
        const MAXIMUM_WALLTIME_EXCEEDED: S::Type = -5;
        match s {
            S::Solve_Succeeded => Self::SolveSucceeded,
            S::Solved_To_Acceptable_Level => Self::SolvedToAcceptableLevel,
            S::Infeasible_Problem_Detected => Self::InfeasibleProblemDetected,
            S::Search_Direction_Becomes_Too_Small => Self::SearchDirectionBecomesTooSmall,
            S::Diverging_Iterates => Self::DivergingIterates,
            S::User_Requested_Stop => Self::UserRequestedStop,
            S::Feasible_Point_Found => Self::FeasiblePointFound,
            S::Maximum_Iterations_Exceeded => Self::MaximumIterationsExceeded,
            S::Restoration_Failed => Self::RestorationFailed,
            S::Error_In_Step_Computation => Self::ErrorInStepComputation,
            S::Maximum_CpuTime_Exceeded => Self::MaximumCpuTimeExceeded,
            S::Not_Enough_Degrees_Of_Freedom => Self::NotEnoughDegreesOfFreedom,
            S::Invalid_Problem_Definition => Self::InvalidProblemDefinition,
            S::Invalid_Option => Self::InvalidOption,
            S::Invalid_Number_Detected => Self::InvalidNumberDetected,
            S::Unrecoverable_Exception => Self::UnrecoverableException,
            S::NonIpopt_Exception_Thrown => Self::NonIpoptExceptionThrown,
            S::Insufficient_Memory => Self::InsufficientMemory,
            MAXIMUM_WALLTIME_EXCEEDED => Self::MaximumWallTimeExceeded,
            _ => Self::InternalError,
        }
    }

    /// Ipopt's own name for the status, e.g. `Solve_Succeeded`.
    pub fn name(self) -> &'static str {
        match self {
            Self::SolveSucceeded => "Solve_Succeeded",
            Self::SolvedToAcceptableLevel => "Solved_To_Acceptable_Level",
            Self::InfeasibleProblemDetected => "Infeasible_Problem_Detected",
            Self::SearchDirectionBecomesTooSmall => "Search_Direction_Becomes_Too_Small",
            Self::DivergingIterates => "Diverging_Iterates",
            Self::UserRequestedStop => "User_Requested_Stop",
            Self::FeasiblePointFound => "Feasible_Point_Found",
            Self::MaximumIterationsExceeded => "Maximum_Iterations_Exceeded",
            Self::RestorationFailed => "Restoration_Failed",
            Self::ErrorInStepComputation => "Error_In_Step_Computation",
            Self::MaximumCpuTimeExceeded => "Maximum_CpuTime_Exceeded",
            Self::NotEnoughDegreesOfFreedom => "Not_Enough_Degrees_Of_Freedom",
            Self::InvalidProblemDefinition => "Invalid_Problem_Definition",
            Self::InvalidOption => "Invalid_Option",
            Self::InvalidNumberDetected => "Invalid_Number_Detected",
            Self::UnrecoverableException => "Unrecoverable_Exception",
            Self::NonIpoptExceptionThrown => "NonIpopt_Exception_Thrown",
            Self::InsufficientMemory => "Insufficient_Memory",
            Self::MaximumWallTimeExceeded => "Maximum_WallTime_Exceeded",
            Self::InternalError => "Internal_Error",
        }
    }

    /// Solved to the requested tolerance (or the acceptable one).
    pub fn is_success(self) -> bool {
        matches!(self, Self::SolveSucceeded | Self::SolvedToAcceptableLevel)
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_known_code_maps_and_unknown_ones_are_internal_errors() {
        assert_eq!(Status::from_raw(0), Status::SolveSucceeded);
        assert_eq!(Status::from_raw(-1), Status::MaximumIterationsExceeded);
        assert_eq!(Status::from_raw(-5), Status::MaximumWallTimeExceeded);
        assert_eq!(Status::from_raw(-199), Status::InternalError);
        // Codes no Ipopt defines: no undefined behaviour, an internal error.
        for raw in [7, 42, -6, -9999, i32::MAX as S::Type] {
            assert_eq!(Status::from_raw(raw), Status::InternalError, "{raw}");
        }
        assert_eq!(Status::from_raw(-5).name(), "Maximum_WallTime_Exceeded");
    }
}
