"""A robot-side environment node and decision maker written against Eclipse Cyclone DDS
(PyPI `cyclonedds`, the DDS of ROS2's rmw_cyclonedds_cpp), with no ROS2 installation.

It speaks the ROS2 wire conventions by hand: topics `rt/<ns>/episode/parameters` etc., type
names `std_msgs::msg::dds_::Float64MultiArray_` and `std_msgs::msg::dds_::String_`, plain
CDR (XCDR1, what ROS2 writes), reliable + volatile + keep-last 10. The crate ibo-cli's test
`tests/ros2.rs` runs it against `ibo optimize --env ros2`, both inside a private network
namespace.

The "robot" returns J(theta) = -sum_i (theta_i - target_i)^2 with target (0.3, -0.2, 0, ..),
computed as products so that Rust recomputes the same float64 bit for bit. With
`--answer-queries` it also answers every query on `<ns>/dm/query` with a mixture: each
coordinate moves half way from x_best to the target, the first one is preferred.

Prints one JSON line per event on stdout and a final {"summary": ...} line.
"""

import argparse
import json
import sys
import time
from dataclasses import dataclass

import cyclonedds.idl.annotations as annotate
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
@annotate.final
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str
    size: uint32
    stride: uint32


@dataclass
@annotate.final
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension]
    data_offset: uint32


@dataclass
@annotate.final
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout
    data: sequence[float64]


@dataclass
@annotate.final
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


TARGET = [0.3, -0.2]


def objective(theta):
    total = 0.0
    for i, value in enumerate(theta):
        delta = value - (TARGET[i] if i < len(TARGET) else 0.0)
        total += delta * delta
    return -total


def framed(episode, values, label):
    data = [float(episode)] + list(values)
    dim = [MultiArrayDimension(label=label, size=len(data), stride=len(data))]
    return Float64MultiArray(layout=MultiArrayLayout(dim=dim, data_offset=0), data=data)


def emit(**fields):
    print(json.dumps(fields), flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--namespace", default="/ibo")
    parser.add_argument("--episodes", type=int, required=True, help="exit after this many")
    parser.add_argument("--answer-queries", action="store_true")
    parser.add_argument("--timeout", type=float, default=120.0, help="give up after seconds")
    args = parser.parse_args()

    ns = args.namespace.rstrip("/")
    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
    participant = DomainParticipant(0)

    def topic(name, kind):
        return Topic(participant, f"rt{ns}/{name}", kind, qos=qos)

    parameters = DataReader(participant, topic("episode/parameters", Float64MultiArray), qos=qos)
    returns = DataWriter(participant, topic("episode/return", Float64MultiArray), qos=qos)
    queries = DataReader(participant, topic("dm/query", String), qos=qos)
    answers = DataWriter(participant, topic("dm/answer", String), qos=qos)

    cache = {}  # episode id -> return: a re-sent episode is answered, not run again
    runs = repeats = answered = 0
    start = time.monotonic()
    while runs < args.episodes:
        if time.monotonic() - start > args.timeout:
            emit(error=f"timed out after {runs} episodes")
            sys.exit(1)
        for message in parameters.take(N=16):
            episode, theta = int(message.data[0]), list(message.data[1:])
            if episode in cache:
                repeats += 1
            else:
                cache[episode] = objective(theta)
                runs += 1
                emit(episode=episode, theta=theta, y=cache[episode])
            returns.write(framed(episode, [cache[episode]], "episode,return"))
        for message in queries.take(N=16):
            query = json.loads(message.data)
            if not args.answer_queries:
                continue
            x_best = query["x_best"]
            x_user = [b + 0.5 * ((TARGET[i] if i < len(TARGET) else 0.0) - b)
                      for i, b in enumerate(x_best)]
            preferred = [i == 0 for i in range(len(x_best))]
            answer = {"query_id": query["query_id"], "kind": "mixture",
                      "x_user": x_user, "preferred": preferred}
            answers.write(String(data=json.dumps(answer)))
            answered += 1
            emit(query_id=query["query_id"], x_user=x_user)
        time.sleep(0.002)
    time.sleep(1.0)  # let the last return be taken before this participant leaves
    emit(summary=True, episodes=runs, repeats=repeats, answered=answered)


if __name__ == "__main__":
    main()
