//! The CLI's fixed choices as clap `ValueEnum`s, mapped to the libraries' enums, and the one
//! parser that reads them with the project's message ("unknown kernel 'cosine'; choose one
//! of: ...") while `--help` lists the possible values.

use clap::builder::{PossibleValue, TypedValueParser};
use clap::error::ErrorKind;
use clap::ValueEnum;
use ibo_core::{Acquisition, Kernel};
use ibo_envs::TaskName;
use ibo_interactive::{MetricConfig, Mode, RateBase};
use std::ffi::OsStr;
use std::marker::PhantomData;

/// Parses a [`ValueEnum`] (exact spelling, case ignored) and names the flag and the choices in
/// its error.
#[derive(Clone)]
pub struct Choice<E> {
    kind: &'static str,
    choices: PhantomData<E>,
}

impl<E> Choice<E> {
    /// A parser for a `kind` ("kernel", "mode", ...).
    pub fn new(kind: &'static str) -> Self {
        Self { kind, choices: PhantomData }
    }
}

fn names<E: ValueEnum>() -> String {
    let names: Vec<String> = E::value_variants()
        .iter()
        .filter_map(|v| v.to_possible_value())
        .map(|p| p.get_name().to_string())
        .collect();
    names.join(", ")
}

impl<E: ValueEnum + Clone + Send + Sync + 'static> TypedValueParser for Choice<E> {
    type Value = E;

    fn parse_ref(
        &self,
        command: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<E, clap::Error> {
        let text = value.to_string_lossy();
        E::from_str(&text, true).map_err(|_| {
            // A flag by its name, a positional argument by its value name (`ibo env <NAME>`).
            let flag = arg
                .map(|a| match (a.get_long(), a.get_value_names().and_then(|v| v.first())) {
                    (Some(long), _) => format!("--{long}"),
                    (None, Some(value)) => format!("<{value}>"),
                    (None, None) => format!("<{}>", a.get_id().as_str().to_uppercase()),
                })
                .unwrap_or_default();
            let message = format!(
                "invalid value for {flag}: unknown {} '{text}'; choose one of: {}\n",
                self.kind,
                names::<E>()
            );
            clap::Error::raw(ErrorKind::InvalidValue, message).with_cmd(command)
        })
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(E::value_variants().iter().filter_map(|v| v.to_possible_value())))
    }
}

/// `--kernel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum KernelArg {
    /// Matern 3/2 or 5/2, whichever has the higher marginal likelihood at each full fit (the
    /// default).
    Auto,
    /// Matern 1/2.
    Matern12,
    /// Matern 3/2 (the paper's).
    Matern32,
    /// Matern 5/2.
    Matern52,
    /// Squared exponential.
    Se,
}

impl KernelArg {
    /// Sets `config`'s kernel: `auto` keeps the library's default choice, a named kernel is
    /// used alone.
    pub fn apply(self, config: &mut ibo_core::OptimizerConfig) {
        let defaults = ibo_core::OptimizerConfig::new(config.space.clone());
        match Option::<Kernel>::from(self) {
            None => {
                config.kernel = defaults.kernel;
                config.kernel_alternatives = defaults.kernel_alternatives;
            }
            Some(kernel) => {
                config.kernel = kernel;
                config.kernel_alternatives.clear();
            }
        }
    }
}

impl From<KernelArg> for Option<Kernel> {
    fn from(kernel: KernelArg) -> Self {
        Some(match kernel {
            KernelArg::Auto => return None,
            KernelArg::Matern12 => Kernel::Matern12,
            KernelArg::Matern32 => Kernel::Matern32,
            KernelArg::Matern52 => Kernel::Matern52,
            KernelArg::Se => Kernel::SquaredExponential,
        })
    }
}

/// `--lengthscales`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LengthscalesArg {
    /// One per parameter, pulled toward their mean (the default).
    Ard,
    /// One shared by every parameter (the paper's GP).
    Isotropic,
    /// Isotropic or ARD by BIC at each full fit.
    Auto,
}

impl From<LengthscalesArg> for ibo_core::Lengthscales {
    fn from(arg: LengthscalesArg) -> Self {
        match arg {
            LengthscalesArg::Ard => Self::Ard,
            LengthscalesArg::Isotropic => Self::Isotropic,
            LengthscalesArg::Auto => Self::Auto,
        }
    }
}

/// `--output-warping`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OutputWarpingArg {
    /// A Yeo-Johnson power transform fitted to the returns (the default).
    YeoJohnson,
    /// Standardization only (the paper's GP).
    None,
}

impl From<OutputWarpingArg> for ibo_core::OutputWarping {
    fn from(arg: OutputWarpingArg) -> Self {
        match arg {
            OutputWarpingArg::YeoJohnson => Self::YeoJohnson,
            OutputWarpingArg::None => Self::None,
        }
    }
}

/// `--prior-mean`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PriorMeanArg {
    /// A constant fitted by marginal likelihood, every other ask under the zero mean (the
    /// default).
    Alternating,
    /// A constant fitted by marginal likelihood.
    Constant,
    /// Zero on the standardized returns (the paper's GP).
    Zero,
}

impl From<PriorMeanArg> for ibo_core::PriorMean {
    fn from(arg: PriorMeanArg) -> Self {
        match arg {
            PriorMeanArg::Alternating => Self::Alternating,
            PriorMeanArg::Constant => Self::Constant,
            PriorMeanArg::Zero => Self::Zero,
        }
    }
}

/// `--acquisition`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AcquisitionArg {
    /// Log-EI, and UCB at asks whose fit reads the values as noisy (the default).
    Auto,
    /// Expected improvement (eq. 5).
    Ei,
    /// Log of expected improvement.
    LogEi,
    /// Probability of improvement (eq. 6).
    Pi,
    /// Upper confidence bound (eq. 7).
    Ucb,
}

impl AcquisitionArg {
    /// The acquisition with margin `kappa` (EI, log-EI, PI) or weight `lambda` (UCB), and
    /// the one for noisy fits (`OptimizerConfig::noisy_acquisition`: `auto`'s UCB with
    /// weight `lambda`, none for a named acquisition), validated.
    pub fn build(
        self,
        kappa: f64,
        lambda: f64,
    ) -> ibo_core::Result<(Acquisition, Option<Acquisition>)> {
        let (acquisition, noisy) = match self {
            Self::Auto => (Acquisition::LogEi { kappa }, Some(Acquisition::Ucb { lambda })),
            Self::Ei => (Acquisition::Ei { kappa }, None),
            Self::LogEi => (Acquisition::LogEi { kappa }, None),
            Self::Pi => (Acquisition::Pi { kappa }, None),
            Self::Ucb => (Acquisition::Ucb { lambda }, None),
        };
        acquisition.validate()?;
        if let Some(noisy) = noisy {
            noisy.validate()?;
        }
        Ok((acquisition, noisy))
    }

    /// Whether `--kappa` (the margin of EI, log-EI and PI) means something here.
    pub fn takes_kappa(self) -> bool {
        self != Self::Ucb
    }

    /// Whether `--lambda` (the weight of UCB) means something here.
    pub fn takes_lambda(self) -> bool {
        matches!(self, Self::Ucb | Self::Auto)
    }
}

/// `--mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Plain BO, never asks.
    Baseline,
    /// The DM marks preferred parameters (eq. 9).
    Preference,
    /// The DM moves parameters (eq. 8).
    Shaping,
    /// Both.
    Mixture,
}

impl From<ModeArg> for Mode {
    fn from(mode: ModeArg) -> Self {
        match mode {
            ModeArg::Baseline => Mode::Baseline,
            ModeArg::Preference => Mode::Preference,
            ModeArg::Shaping => Mode::Shaping,
            ModeArg::Mixture => Mode::Mixture,
        }
    }
}

/// `ibo serve --mode`: the interactive modes only, since a session on the page exists to ask
/// its decision maker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InteractiveModeArg {
    /// The DM marks preferred parameters (eq. 9).
    Preference,
    /// The DM moves parameters (eq. 8).
    Shaping,
    /// Both.
    Mixture,
}

impl From<InteractiveModeArg> for Mode {
    fn from(mode: InteractiveModeArg) -> Self {
        match mode {
            InteractiveModeArg::Preference => Mode::Preference,
            InteractiveModeArg::Shaping => Mode::Shaping,
            InteractiveModeArg::Mixture => Mode::Mixture,
        }
    }
}

/// `--metric`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MetricArg {
    /// Ask when a uniform draw exceeds epsilon.
    Random,
    /// Ask every N episodes.
    Regular,
    /// Ask when the best value stops improving.
    Improvement,
}

impl MetricArg {
    /// The metric at its defaults.
    pub fn defaults(self) -> MetricConfig {
        match self {
            Self::Random => MetricConfig::random(),
            Self::Regular => MetricConfig::regular(),
            Self::Improvement => MetricConfig::improvement(),
        }
    }
}

/// `--relative-to`: the base of the improvement metric's rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RateBaseArg {
    /// The run's mean improvement per episode (the default).
    Run,
    /// |best| at the window's start (the definition of sessions saved before `run` existed).
    Best,
}

impl From<RateBaseArg> for RateBase {
    fn from(arg: RateBaseArg) -> Self {
        match arg {
            RateBaseArg::Run => RateBase::Run,
            RateBaseArg::Best => RateBase::Best,
        }
    }
}

/// `--dm`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DmArg {
    /// The simulated decision maker (reproducible).
    Simulated,
    /// A decision maker on ROS2 topics (NS/dm/query, NS/dm/answer).
    Ros2,
}

/// `--env`: a shipped task on the local simulator, or an environment node over ROS2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EnvArg {
    /// CartPole-v1.
    Cartpole,
    /// Reacher hard.
    Reacher,
    /// Planar Panda reach.
    Panda,
    /// CartPole-v1 with 15 Gaussian RBFs at Halton points (the calibrated task).
    CartpoleHalton,
    /// Reacher hard with a target reached in one swing (the calibrated task).
    ReacherNear,
    /// Planar Panda reach along a Cartesian path (ProMP via positions).
    PandaCartesian,
    /// An environment node over ROS2 topics (needs --ros2-task or --bounds).
    Ros2,
}

impl EnvArg {
    /// The local task, `None` for ROS2.
    pub fn task(self) -> Option<TaskName> {
        match self {
            Self::Cartpole => Some(TaskName::Cartpole),
            Self::Reacher => Some(TaskName::Reacher),
            Self::Panda => Some(TaskName::Panda),
            Self::CartpoleHalton => Some(TaskName::CartpoleHalton),
            Self::ReacherNear => Some(TaskName::ReacherNear),
            Self::PandaCartesian => Some(TaskName::PandaCartesian),
            Self::Ros2 => None,
        }
    }
}

/// `--ros2-task`, `ibo env NAME`, `ibo ros2 env --env`: a shipped task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TaskArg {
    /// CartPole-v1.
    Cartpole,
    /// Reacher hard.
    Reacher,
    /// Planar Panda reach.
    Panda,
    /// CartPole-v1 with 15 Gaussian RBFs at Halton points (the calibrated task).
    CartpoleHalton,
    /// Reacher hard with a target reached in one swing (the calibrated task).
    ReacherNear,
    /// Planar Panda reach along a Cartesian path (ProMP via positions).
    PandaCartesian,
}

impl From<TaskArg> for TaskName {
    fn from(task: TaskArg) -> Self {
        match task {
            TaskArg::Cartpole => TaskName::Cartpole,
            TaskArg::Reacher => TaskName::Reacher,
            TaskArg::Panda => TaskName::Panda,
            TaskArg::CartpoleHalton => TaskName::CartpoleHalton,
            TaskArg::ReacherNear => TaskName::ReacherNear,
            TaskArg::PandaCartesian => TaskName::PandaCartesian,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CLI's names are the libraries' names (`Kernel`'s and `Mode`'s own parsers accept
    /// every one and map it to the same value).
    #[test]
    fn names_agree_with_the_libraries() {
        for kernel in KernelArg::value_variants() {
            let name = kernel.to_possible_value().unwrap().get_name().to_string();
            match Option::<Kernel>::from(*kernel) {
                Some(k) => assert_eq!(name.parse::<Kernel>().unwrap(), k, "{name}"),
                None => assert_eq!(name, "auto"),
            }
        }
        for mode in ModeArg::value_variants() {
            let name = mode.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(name.parse::<Mode>().unwrap(), Mode::from(*mode), "{name}");
        }
        for mode in InteractiveModeArg::value_variants() {
            let name = mode.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(name.parse::<Mode>().unwrap(), Mode::from(*mode), "{name}");
            assert!(Mode::from(*mode).is_interactive(), "{name}");
        }
        for task in TaskArg::value_variants() {
            let name = task.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(name.parse::<TaskName>().unwrap(), TaskName::from(*task), "{name}");
        }
        let log_ei = AcquisitionArg::LogEi.to_possible_value().unwrap();
        assert_eq!(log_ei.get_name(), "log-ei");
        assert_eq!(
            AcquisitionArg::LogEi.build(0.0, 2.0).unwrap(),
            (Acquisition::from_name("log-ei", 0.0, 2.0).unwrap(), None)
        );
        // `auto` is the library's default pair.
        let defaults =
            ibo_core::OptimizerConfig::new(ibo_core::Space::from_bounds(&[(0.0, 1.0)]).unwrap());
        assert_eq!(
            AcquisitionArg::Auto.build(0.0, ibo_core::DEFAULT_UCB_LAMBDA).unwrap(),
            (defaults.acquisition, defaults.noisy_acquisition)
        );
    }
}
