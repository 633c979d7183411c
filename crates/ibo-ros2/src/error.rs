//! The one error type of `ibo-ros2`. Every message says what to do about it.

use std::time::Duration;

/// Errors of the ROS2 layer.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The process sees network interfaces other than `lo` and `IBO_ROS2_NETWORK=host` is not
    /// set: DDS discovery would multicast on those networks.
    #[error(
        "refusing to start DDS: this process sees the network interfaces {interfaces:?}, not only \
         `lo`. DDS discovery multicasts on every interface. Run inside a private network \
         namespace (scripts/ros2-test.sh shows how: `unshare -n`, then `ip link set lo up`, \
         `ip link set lo multicast on`, `ip route add 224.0.0.0/4 dev lo`), or, on a robot \
         network where that traffic is wanted, set {var}=host"
    )]
    HostNetwork {
        /// Interface names from `/proc/self/net/dev`.
        interfaces: Vec<String>,
        /// The environment variable that allows the host network.
        var: &'static str,
    },
    /// `IBO_ROS2_NETWORK` holds something other than `host` or `isolated`.
    #[error(
        "{var}={value:?} is not understood: use `host` (allow every interface) or leave it unset"
    )]
    NetworkSetting {
        /// The variable's name.
        var: &'static str,
        /// Its value.
        value: String,
    },
    /// A ROS2 name (namespace or topic) that ROS2 would reject.
    #[error("invalid ROS2 namespace {name:?}: {reason}")]
    Name {
        /// The name as given.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An environment node name that cannot be part of a topic name.
    #[error("invalid environment node name {name:?}: {reason} (e.g. `robot_1`)")]
    NodeName {
        /// The name as given.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// `ROS_DOMAIN_ID` is not a number in 0..=232.
    #[error("ROS_DOMAIN_ID={0:?} is not a domain id: use a whole number from 0 to 232")]
    DomainId(String),
    /// RustDDS failed to create or use an entity.
    #[error("DDS {what}: {detail}")]
    Dds {
        /// The operation.
        what: &'static str,
        /// RustDDS's message.
        detail: String,
    },
    /// A message that does not follow the documented layout.
    #[error("malformed message on {topic}: {reason}")]
    Message {
        /// ROS2 topic name.
        topic: String,
        /// What is wrong.
        reason: String,
    },
    /// No return arrived for an episode within the timeout.
    #[error(
        "no return for episode {episode} on {return_topic} within {timeout:?}: {subscribers} \
         environment node(s) subscribe to {parameters_topic}. Start one in the same network and \
         ROS_DOMAIN_ID, e.g. `ibo ros2 env --env cartpole --namespace {namespace}`, or raise \
         --episode-timeout if an episode takes longer"
    )]
    NoReturn {
        /// The episode id.
        episode: u64,
        /// Where the return was expected.
        return_topic: String,
        /// Where the parameters went.
        parameters_topic: String,
        /// The namespace, for the suggested command.
        namespace: String,
        /// How long we waited.
        timeout: Duration,
        /// Matched subscribers of the parameters topic when the wait ended.
        subscribers: i32,
    },
    /// The environment node reported that it could not run an episode.
    #[error("the environment node could not run episode {episode}: {message}")]
    Environment {
        /// The episode id.
        episode: u64,
        /// The node's message.
        message: String,
    },
    /// Wrong number of parameters or a non-finite value given to the remote environment.
    #[error("{0}")]
    Input(String),
    /// The local task of an environment node failed.
    #[error(transparent)]
    Task(#[from] ibo_envs::EnvError),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Wraps a RustDDS error with the operation that failed.
pub(crate) fn dds<E: std::fmt::Display>(what: &'static str) -> impl FnOnce(E) -> Error {
    move |error| Error::Dds { what, detail: error.to_string() }
}
