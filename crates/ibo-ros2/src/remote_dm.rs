//! A decision maker on the other end of two topics, so that another GUI or a teleoperation
//! tool can answer Algorithm 1's queries.
//!
//! Each query goes out on `NS/dm/query` as a `std_msgs/String` holding the JSON of
//! [`Query`] plus a `"query_id"`, e.g.
//! `{"query_id": 7, "episode": 12, "x_best": [..], "best_return": -3.2, "space": {..},
//! "allowed": ["shaping", "preference", "mixture"]}`. The answer comes back on `NS/dm/answer`
//! as the JSON of [`Feedback`] plus the same `"query_id"`, e.g.
//! `{"query_id": 7, "kind": "mixture", "x_user": [..], "preferred": [true, false]}`.
//!
//! Answers with another id are dropped. An answer that fails [`Query::validate`] is dropped
//! with an [`DmEvent::Rejected`] and the query is published again. Without a valid answer
//! within the answer timeout the decision maker answers [`Feedback::Skip`], and the episode
//! runs as a BO step.

use crate::error::Result;
use crate::messages::StringMessage;
use crate::node::{take_all, write, Matches, Node, Reader, Writer};
use crate::remote_env::POLL;
use crate::topics::Topics;
use ibo_interactive::{DecisionMaker, Feedback, Query, Reply};
use serde_json::Value;
use std::time::{Duration, Instant};

/// Something the front end may want to report.
#[derive(Debug, Clone, PartialEq)]
pub enum DmEvent {
    /// An answer that did not decode or validate.
    Rejected {
        /// The query id.
        query_id: u64,
        /// Why.
        reason: String,
    },
    /// No valid answer in time: the query was skipped.
    TimedOut {
        /// The query id.
        query_id: u64,
    },
}

/// Publishes queries and waits for answers (see the [module docs](self)).
pub struct RemoteDecisionMaker {
    node: Node,
    queries: Writer<StringMessage>,
    answers: Reader<StringMessage>,
    matches: Matches,
    answer_timeout: Duration,
    next_id: u64,
    events: Vec<DmEvent>,
}

impl RemoteDecisionMaker {
    /// Joins the domain (after [`crate::network::check`]); a query without a valid answer
    /// within `answer_timeout` is skipped.
    pub fn connect(namespace: &str, answer_timeout: Duration) -> Result<Self> {
        let node = Node::new(namespace)?;
        let topics = node.topics().clone();
        let queries = node.string_writer(&topics.query)?;
        let answers = node.string_reader(&topics.answer)?;
        Ok(Self {
            node,
            queries,
            answers,
            matches: Matches::default(),
            answer_timeout,
            next_id: 0,
            events: Vec::new(),
        })
    }

    /// The topics used.
    pub fn topics(&self) -> &Topics {
        self.node.topics()
    }

    /// The events since the last call.
    pub fn drain_events(&mut self) -> Vec<DmEvent> {
        std::mem::take(&mut self.events)
    }

    /// Publishes `query` and waits for its answer; `Skip` after the timeout.
    pub fn ask(&mut self, query: &Query) -> Result<Feedback> {
        let query_id = self.next_id;
        self.next_id += 1;
        let mut object = serde_json::to_value(query).expect("a query serializes");
        object["query_id"] = Value::from(query_id);
        let message = StringMessage { data: object.to_string() };
        let topic = self.node.topics().query.clone();
        self.matches.update(&self.queries);
        write(&self.queries, message.clone(), &topic)?;
        let start = Instant::now();
        while start.elapsed() < self.answer_timeout {
            let mut resend = self.matches.update(&self.queries) > 0;
            for answer in take_all(&mut self.answers) {
                match self.check(query, query_id, &answer.data) {
                    Ok(Some(feedback)) => return Ok(feedback),
                    Ok(None) => {}
                    Err(reason) => {
                        self.events.push(DmEvent::Rejected { query_id, reason });
                        resend = true;
                    }
                }
            }
            if resend {
                write(&self.queries, message.clone(), &topic)?;
            }
            std::thread::sleep(POLL);
        }
        self.events.push(DmEvent::TimedOut { query_id });
        Ok(Feedback::Skip)
    }

    /// `Ok(Some)` for a valid answer to `query_id`, `Ok(None)` for another id, `Err` with the
    /// reason for an answer to `query_id` that does not decode or validate.
    fn check(
        &self,
        query: &Query,
        query_id: u64,
        text: &str,
    ) -> std::result::Result<Option<Feedback>, String> {
        let value: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
        if value.get("query_id").and_then(Value::as_u64) != Some(query_id) {
            return Ok(None);
        }
        let feedback: Feedback = serde_json::from_value(value).map_err(|e| {
            format!("not a feedback object ({e}); send {{\"query_id\", \"kind\", ..}}")
        })?;
        query.validate(&feedback).map_err(|e| e.to_string())?;
        Ok(Some(feedback))
    }
}

impl DecisionMaker for RemoteDecisionMaker {
    /// [`RemoteDecisionMaker::ask`]; a DDS failure is reported as an event and skips.
    fn respond(&mut self, query: &Query) -> Reply {
        Reply::Answer(match self.ask(query) {
            Ok(feedback) => feedback,
            Err(error) => {
                let query_id = self.next_id.saturating_sub(1);
                self.events.push(DmEvent::Rejected { query_id, reason: error.to_string() });
                Feedback::Skip
            }
        })
    }
}
