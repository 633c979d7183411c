//! The topic names of one `ibo` namespace, as ROS2 names (`/ibo/episode/parameters`) and as
//! the DDS topic names a ROS2 RMW uses for them (`rt/ibo/episode/parameters`).

use crate::error::{Error, Result};

/// Namespace used when none is given.
pub const DEFAULT_NAMESPACE: &str = "/ibo";

/// One topic: its ROS2 name and its DDS name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicName {
    /// The ROS2 name, e.g. `/ibo/episode/parameters`.
    pub ros: String,
    /// The DDS name, `rt` + the ROS2 name, e.g. `rt/ibo/episode/parameters`.
    pub dds: String,
}

impl TopicName {
    fn new(namespace: &str, relative: &str) -> Self {
        let ros = if namespace == "/" {
            format!("/{relative}")
        } else {
            format!("{namespace}/{relative}")
        };
        let dds = format!("rt{ros}");
        Self { ros, dds }
    }
}

/// All topics of one namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// The validated namespace, e.g. `/ibo` (or `/` for the root).
    pub namespace: String,
    /// `NS/episode/parameters`: optimizer to environment, `[episode, theta..]`.
    pub parameters: TopicName,
    /// `NS/episode/return`: environment to optimizer, `[episode, J]`.
    pub episode_return: TopicName,
    /// `NS/episode/error`: environment to optimizer, JSON `{"episode", "error"}`.
    pub error: TopicName,
    /// `NS/episode/trace`: environment to anyone, JSON `{"episode", "task", "trace"}`.
    pub trace: TopicName,
    /// `NS/dm/query`: optimizer to decision maker, JSON query.
    pub query: TopicName,
    /// `NS/dm/answer`: decision maker to optimizer, JSON feedback.
    pub answer: TopicName,
    /// `NS/env/announce`: an identified environment node to the optimizer, JSON
    /// `{"node", "episode"}` every [`crate::env_node::HEARTBEAT`] (see [`crate::pool`]).
    pub announce: TopicName,
}

impl Topics {
    /// The topics under `namespace`. A missing leading `/` is added (`ibo` is `/ibo`); a
    /// trailing `/` is dropped. Errors name the rule broken: tokens of letters, digits and
    /// `_`, not starting with a digit, no empty token.
    ///
    /// ```
    /// let topics = ibo_ros2::Topics::new("lab/franka").unwrap();
    /// assert_eq!(topics.parameters.ros, "/lab/franka/episode/parameters");
    /// assert_eq!(topics.episode_return.dds, "rt/lab/franka/episode/return");
    /// assert!(ibo_ros2::Topics::new("/lab/2nd").is_err());
    /// ```
    pub fn new(namespace: &str) -> Result<Self> {
        let namespace = normalize(namespace)?;
        let topic = |relative: &str| TopicName::new(&namespace, relative);
        Ok(Self {
            parameters: topic("episode/parameters"),
            episode_return: topic("episode/return"),
            error: topic("episode/error"),
            trace: topic("episode/trace"),
            query: topic("dm/query"),
            answer: topic("dm/answer"),
            announce: topic("env/announce"),
            namespace,
        })
    }

    /// `NS/env/NODE/parameters`: the parameters addressed to the identified node `node`, in
    /// the layout of [`Topics::parameters`]. Errors: a node name that is not one token of
    /// letters, digits and `_` starting with a letter or `_`.
    ///
    /// ```
    /// let topics = ibo_ros2::Topics::new("/ibo").unwrap();
    /// assert_eq!(topics.node_parameters("panda_2").unwrap().ros, "/ibo/env/panda_2/parameters");
    /// assert!(topics.node_parameters("a/b").is_err());
    /// ```
    pub fn node_parameters(&self, node: &str) -> Result<TopicName> {
        validate_node_name(node)?;
        Ok(TopicName::new(&self.namespace, &format!("env/{node}/parameters")))
    }
}

/// What breaks ROS2's rule for one name token (letters, digits and `_`, not starting with a
/// digit, not empty).
enum TokenProblem {
    Empty,
    Digit,
    Characters,
}

fn token_problem(token: &str) -> Option<TokenProblem> {
    match token.chars().next() {
        None => Some(TokenProblem::Empty),
        Some(first) if first.is_ascii_digit() => Some(TokenProblem::Digit),
        _ if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => {
            Some(TokenProblem::Characters)
        }
        _ => None,
    }
}

/// Checks that `node` can name an environment node: one ROS2 name token.
pub fn validate_node_name(node: &str) -> Result<()> {
    let reason = match token_problem(node) {
        None => return Ok(()),
        Some(TokenProblem::Empty) => "a node name cannot be empty",
        Some(TokenProblem::Digit) => "a node name starts with a letter or _, not a digit",
        Some(TokenProblem::Characters) => "a node name has only letters, digits and '_'",
    };
    Err(Error::NodeName { name: node.to_string(), reason: reason.to_string() })
}

fn normalize(namespace: &str) -> Result<String> {
    let invalid =
        |reason: &str| Error::Name { name: namespace.to_string(), reason: reason.to_string() };
    let trimmed = namespace.trim_start_matches('/').trim_end_matches('/');
    if trimmed.is_empty() {
        return Ok("/".to_string());
    }
    for token in trimmed.split('/') {
        match token_problem(token) {
            None => {}
            Some(TokenProblem::Empty) => return Err(invalid("it contains an empty token ('//')")),
            Some(TokenProblem::Digit) => {
                return Err(invalid(
                    "a token starts with a digit; start each one with a letter or _",
                ))
            }
            Some(TokenProblem::Characters) => {
                return Err(invalid("use only letters, digits, '_' and '/' separators"))
            }
        }
    }
    Ok(format!("/{trimmed}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_namespace_gives_the_documented_names() {
        let topics = Topics::new(DEFAULT_NAMESPACE).unwrap();
        let names: Vec<(&str, &str)> = [
            &topics.parameters,
            &topics.episode_return,
            &topics.error,
            &topics.trace,
            &topics.query,
            &topics.answer,
        ]
        .iter()
        .map(|t| (t.ros.as_str(), t.dds.as_str()))
        .collect();
        assert_eq!(
            names,
            vec![
                ("/ibo/episode/parameters", "rt/ibo/episode/parameters"),
                ("/ibo/episode/return", "rt/ibo/episode/return"),
                ("/ibo/episode/error", "rt/ibo/episode/error"),
                ("/ibo/episode/trace", "rt/ibo/episode/trace"),
                ("/ibo/dm/query", "rt/ibo/dm/query"),
                ("/ibo/dm/answer", "rt/ibo/dm/answer"),
            ]
        );
    }

    #[test]
    fn root_and_sloppy_namespaces_normalize() {
        assert_eq!(Topics::new("/").unwrap().parameters.dds, "rt/episode/parameters");
        assert_eq!(Topics::new("").unwrap().namespace, "/");
        assert_eq!(Topics::new("robot_1/").unwrap().namespace, "/robot_1");
    }

    #[test]
    fn invalid_namespaces_say_why() {
        for (bad, why) in [("a//b", "empty token"), ("/9a", "digit"), ("/a-b", "letters")] {
            let error = Topics::new(bad).unwrap_err().to_string();
            assert!(error.contains(why), "{bad}: {error}");
        }
    }
}
