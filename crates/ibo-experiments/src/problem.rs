//! What the runs of an experiment optimize: a shipped task (its return is maximized) or a
//! benchmark function on a box (minimized, for `ibo compare`).

use ibo_core::functions::{by_name, TestFunction};
use ibo_core::objective::{FunctionObjective, Objective};
use ibo_core::{Direction, Space};
use ibo_envs::TaskName;

/// The problem of an experiment.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// A shipped task; the simulated DM knows its reference solution.
    Task(TaskName),
    /// A benchmark function (`ibo_core::functions`) of dimension `dim` on `space`; the
    /// simulated DM knows its first published minimizer.
    Function {
        /// The function's name as `by_name` accepts it.
        name: String,
        /// Its dimension.
        dim: usize,
        /// The search box (the published one, or the user's).
        space: Space,
    },
}

impl Problem {
    /// A benchmark function on `space` (its published box when `None`). Errors name the
    /// problem: an unknown name, a box of another dimension.
    pub fn function(name: &str, dim: usize, space: Option<Space>) -> ibo_core::Result<Self> {
        let function = by_name(name, Some(dim))?;
        let space = match space {
            Some(space) if space.dim() != function.dim() => {
                return Err(ibo_core::Error::DimensionMismatch {
                    expected: function.dim(),
                    got: space.dim(),
                })
            }
            Some(space) => space,
            None => Space::from_bounds(&function.bounds())?,
        };
        Ok(Self::Function { name: function.name().to_string(), dim: function.dim(), space })
    }

    fn test_function(name: &str, dim: usize) -> Box<dyn TestFunction> {
        by_name(name, Some(dim)).expect("the function was validated when the problem was built")
    }

    /// The search space.
    pub fn space(&self) -> Space {
        match self {
            Self::Task(task) => task.task().space().clone(),
            Self::Function { space, .. } => space.clone(),
        }
    }

    /// Maximize a task's return, minimize a benchmark function.
    pub fn direction(&self) -> Direction {
        match self {
            Self::Task(_) => Direction::Maximize,
            Self::Function { .. } => Direction::Minimize,
        }
    }

    /// The simulated DM's reference point (user units).
    pub fn x_ref(&self) -> Vec<f64> {
        match self {
            Self::Task(task) => task.task().x_ref().to_vec(),
            Self::Function { name, dim, .. } => {
                Self::test_function(name, *dim).minimizers()[0].clone()
            }
        }
    }

    /// A fresh objective (each worker thread evaluates with its own).
    pub fn objective(&self) -> Box<dyn Objective + Send> {
        match self {
            Self::Task(task) => Box::new(task.task()),
            Self::Function { name, dim, .. } => {
                Box::new(FunctionObjective(Self::test_function(name, *dim)))
            }
        }
    }

    /// The known optimum value, for a benchmark function.
    pub fn minimum(&self) -> Option<f64> {
        match self {
            Self::Task(_) => None,
            Self::Function { name, dim, .. } => Some(Self::test_function(name, *dim).minimum()),
        }
    }

    /// `cartpole`, or `levy-15`.
    pub fn label(&self) -> String {
        match self {
            Self::Task(task) => task.name().to_string(),
            Self::Function { name, dim, .. } => format!("{name}-{dim}"),
        }
    }
}
