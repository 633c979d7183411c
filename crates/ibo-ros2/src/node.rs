//! One DDS participant with the `ibo` topics of a namespace, and typed readers and writers
//! on them with the QoS that every `ibo` topic uses.

use crate::error::{dds, Error, Result};
use crate::messages::{Float64MultiArray, StringMessage, FLOAT64_MULTI_ARRAY_TYPE, STRING_TYPE};
use crate::network;
use crate::topics::{TopicName, Topics};
use rustdds::no_key::{DataReader, DataWriter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    CDRDeserializerAdapter, CDRSerializerAdapter, DataWriterStatus, DomainParticipant, Publisher,
    QosPolicies, QosPolicyBuilder, StatusEvented, Subscriber, TopicKind,
};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::time::Duration;

/// Depth of the keep-last history: ROS2's default (`rclpy`'s `qos_profile=10`).
pub const HISTORY_DEPTH: i32 = 10;

/// Time a reliable write may block when the history is full.
const MAX_BLOCKING: Duration = Duration::from_millis(100);

/// The QoS of every `ibo` topic: reliable, volatile, keep last [`HISTORY_DEPTH`]. This is
/// ROS2's default profile, so `create_subscription(Float64MultiArray, topic, 10)` matches.
pub fn qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_std(MAX_BLOCKING),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: HISTORY_DEPTH })
        .build()
}

/// The ROS2 domain: `ROS_DOMAIN_ID` (0 to 232), default 0.
pub fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(text) if text.trim().is_empty() => Ok(0),
        Ok(text) => match text.trim().parse::<u16>() {
            Ok(id) if id <= 232 => Ok(id),
            _ => Err(Error::DomainId(text)),
        },
    }
}

/// A writer of `T` in plain little-endian CDR.
pub type Writer<T> = DataWriter<T, CDRSerializerAdapter<T>>;
/// A reader of `T` in plain CDR (either byte order).
pub type Reader<T> = DataReader<T, CDRDeserializerAdapter<T>>;

/// A DDS participant joined to ROS2 domain [`domain_id`], with the topics of one namespace.
pub struct Node {
    participant: DomainParticipant,
    publisher: Publisher,
    subscriber: Subscriber,
    topics: Topics,
}

impl Node {
    /// Passes [`network::check`], then joins the domain. `namespace` as in [`Topics::new`].
    pub fn new(namespace: &str) -> Result<Self> {
        let topics = Topics::new(namespace)?;
        network::check()?;
        let participant =
            DomainParticipant::new(domain_id()?).map_err(dds("create the participant"))?;
        let publisher = participant.create_publisher(&qos()).map_err(dds("create a publisher"))?;
        let subscriber =
            participant.create_subscriber(&qos()).map_err(dds("create a subscriber"))?;
        Ok(Self { participant, publisher, subscriber, topics })
    }

    /// The topics of this node's namespace.
    pub fn topics(&self) -> &Topics {
        &self.topics
    }

    fn topic(&self, name: &TopicName, type_name: &str) -> Result<rustdds::Topic> {
        self.participant
            .create_topic(name.dds.clone(), type_name.to_string(), &qos(), TopicKind::NoKey)
            .map_err(dds("create a topic"))
    }

    fn writer<T: Serialize>(&self, name: &TopicName, type_name: &str) -> Result<Writer<T>> {
        let topic = self.topic(name, type_name)?;
        self.publisher
            .create_datawriter_no_key::<T, CDRSerializerAdapter<T>>(&topic, None)
            .map_err(dds("create a data writer"))
    }

    fn reader<T: DeserializeOwned + 'static>(
        &self,
        name: &TopicName,
        type_name: &str,
    ) -> Result<Reader<T>> {
        let topic = self.topic(name, type_name)?;
        self.subscriber
            .create_datareader_no_key::<T, CDRDeserializerAdapter<T>>(&topic, None)
            .map_err(dds("create a data reader"))
    }

    /// A `std_msgs/Float64MultiArray` writer on `name`.
    pub fn array_writer(&self, name: &TopicName) -> Result<Writer<Float64MultiArray>> {
        self.writer(name, FLOAT64_MULTI_ARRAY_TYPE)
    }

    /// A `std_msgs/Float64MultiArray` reader on `name`.
    pub fn array_reader(&self, name: &TopicName) -> Result<Reader<Float64MultiArray>> {
        self.reader(name, FLOAT64_MULTI_ARRAY_TYPE)
    }

    /// A `std_msgs/String` writer on `name`.
    pub fn string_writer(&self, name: &TopicName) -> Result<Writer<StringMessage>> {
        self.writer(name, STRING_TYPE)
    }

    /// A `std_msgs/String` reader on `name`.
    pub fn string_reader(&self, name: &TopicName) -> Result<Reader<StringMessage>> {
        self.reader(name, STRING_TYPE)
    }
}

/// Writes `message`, naming `topic` in the error.
pub fn write<T>(writer: &Writer<T>, message: T, topic: &TopicName) -> Result<()>
where
    T: Serialize,
{
    writer
        .write(message, None)
        .map_err(|e| Error::Dds { what: "write", detail: format!("{} on {}", e, topic.ros) })
}

/// Takes every sample waiting in `reader`. Samples that do not decode are skipped: a
/// stranger on the topic must not stop the session.
pub fn take_all<T: DeserializeOwned + 'static>(reader: &mut Reader<T>) -> Vec<T> {
    let mut samples = Vec::new();
    let mut failures = 0;
    while failures < 100 {
        match reader.take_next_sample() {
            Ok(Some(sample)) => samples.push(sample.into_value()),
            Ok(None) => break,
            Err(_) => failures += 1,
        }
    }
    samples
}

/// Counts the subscriptions matched to a writer from its status events.
#[derive(Debug, Default)]
pub struct Matches {
    /// Subscriptions matched now.
    pub current: i32,
    /// Subscriptions ever matched.
    pub total: i32,
}

impl Matches {
    /// Reads the writer's pending status events. Returns how many new subscriptions matched
    /// since the last call (a restarted node is a new subscription).
    pub fn update<T>(&mut self, writer: &Writer<T>) -> i32
    where
        T: Serialize,
    {
        let before = self.total;
        while let Some(status) = writer.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { total, current, .. } = status {
                self.total = total.count();
                self.current = current.count();
            }
        }
        self.total - before
    }
}
