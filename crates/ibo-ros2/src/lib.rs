//! # ibo-ros2: the optimizer, the environment and the decision maker over ROS2 topics
//!
//! The paper's system is a ROS2 application: Bayesian optimization, the RL environment
//! (representation model + robot or simulator) and the web interface exchange data over
//! topics, so a lab can swap the simulator for a real robot without touching the optimizer.
//! This crate speaks ROS2's wire conventions directly over RustDDS, so no ROS2 installation
//! is needed: topic `/ibo/episode/parameters` is the DDS topic `rt/ibo/episode/parameters`,
//! and the types are `std_msgs` in plain CDR (see [`messages`]).
//!
//! | topic (namespace `NS`, default `/ibo`) | type | from, to | content |
//! |---|---|---|---|
//! | `NS/episode/parameters` | `std_msgs/Float64MultiArray` | optimizer to environment | `[episode, theta_1 .. theta_d]` |
//! | `NS/episode/return` | `std_msgs/Float64MultiArray` | environment to optimizer | `[episode, J]` |
//! | `NS/episode/error` | `std_msgs/String` | environment to optimizer | `{"episode", "error"}` |
//! | `NS/episode/trace` | `std_msgs/String` | environment to anyone (optional) | `{"episode", "task", "return", "trace"}` |
//! | `NS/dm/query` | `std_msgs/String` | optimizer to DM | [`ibo_interactive::Query`] JSON + `"query_id"` |
//! | `NS/dm/answer` | `std_msgs/String` | DM to optimizer | [`ibo_interactive::Feedback`] JSON + `"query_id"` |
//! | `NS/env/announce` | `std_msgs/String` | identified environment to optimizer, every second | `{"node": NAME, "episode": id or null}` |
//! | `NS/env/NAME/parameters` | `std_msgs/Float64MultiArray` | optimizer to the environment NAME | `[episode, theta_1 .. theta_d]` |
//!
//! Every topic is reliable, volatile, keep-last 10 ([`node::qos`]): ROS2's default profile.
//!
//! - [`RemoteEnvironment`]: the optimizer's blocking `evaluate(theta) -> J`, with episode
//!   ids, re-sending to restarted nodes and a timeout ([`remote_env`]).
//! - [`EnvironmentPool`]: several environment nodes running episodes at once, a node that
//!   dies or falls silent replaced by another ([`pool`]).
//! - [`EnvironmentNode`]: runs an [`ibo_envs::Task`] for whoever publishes parameters.
//! - [`RemoteDecisionMaker`]: an [`ibo_interactive::DecisionMaker`] answered over topics.
//! - [`network`]: DDS starts only in a private network namespace or with
//!   `IBO_ROS2_NETWORK=host`.

#![deny(missing_docs)]

pub mod env_node;
pub mod error;
pub mod messages;
pub mod network;
pub mod node;
pub mod pool;
pub mod remote_dm;
pub mod remote_env;
pub mod topics;

pub use env_node::{EnvironmentNode, EnvironmentNodeConfig, Served};
pub use error::{Error, Result};
pub use messages::{Float64MultiArray, MultiArrayDimension, MultiArrayLayout, StringMessage};
pub use node::Node;
pub use pool::{EnvironmentPool, PoolConfig};
pub use remote_dm::{DmEvent, RemoteDecisionMaker};
pub use remote_env::{Event, RemoteEnvironment, RemoteEnvironmentConfig};
pub use topics::{TopicName, Topics, DEFAULT_NAMESPACE};
