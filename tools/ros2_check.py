#!/usr/bin/env python3
"""The ROS 2 node of a stereopilot binary, checked by an independent DDS: Eclipse Cyclone DDS
(the `cyclonedds` package, the DDS under ROS 2's rmw_cyclonedds_cpp), no ROS installation.

    .venv/bin/python tools/ros2_check.py target/release/stereopilot

`sim --world blank-wall --ros2` runs in a domain and namespace of its own; this peer, with the
ROS 2 message types written here as IDL structs under their DDS names
(`sensor_msgs::msg::dds_::Image_`, ...) on the ROS 2 topic names (`rt/<ns>/disparity`):

1. receives a disparity image: 32FC1, little-endian, step = 4 x width, data = step x height,
   NaN where the map has no disparity (the blank wall gives plenty) and no -1, finite values
   in 0..64; and its camera_info, the simulator's camera (277.13 px focal length at 320x240);
2. receives cmd_vel and the status: the Twist is the robot model's velocity of the motor
   levels the status says were sent (m/s and rad/s from top speed and wheel base);
3. publishes its own Twist on cmd_vel_in (reversing at 0.2 m/s, 20 times a second): the
   status says manual, the sent levels are the Twist's (-6, -6), cmd_vel reverses; after it
   goes quiet the command expires (stop), and `auto` on the mode topic gives the robot back;
4. stops sim with SIGINT: it exits 0 and says what the node cost.

Discovery stays on this machine: Cyclone is given the loopback interface and, as `lo` has no
multicast here, the loopback address as its unicast peer (CYCLONEDDS_URI below); RustDDS
answers Cyclone's unicast announcements, so no multicast is needed on either side.
"""
import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

CYCLONE_XML = """<CycloneDDS><Domain id="any"><General>
<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"""
os.environ.setdefault("CYCLONEDDS_URI", CYCLONE_XML)

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
import cyclonedds.idl.types as t  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
import numpy as np  # noqa: E402


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: t.uint32
    width: t.uint32
    encoding: str
    is_bigendian: t.uint8
    step: t.uint32
    data: t.sequence[t.uint8]


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: t.uint32
    y_offset: t.uint32
    height: t.uint32
    width: t.uint32
    do_rectify: bool


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header
    height: t.uint32
    width: t.uint32
    distortion_model: str
    d: t.sequence[t.float64]
    k: t.array[t.float64, 9]
    r: t.array[t.float64, 9]
    p: t.array[t.float64, 12]
    binning_x: t.uint32
    binning_y: t.uint32
    roi: RegionOfInterest


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


def check(cond, what):
    if not cond:
        raise SystemExit(f"ros2 check FAILED: {what}")


def twist_of(left, right, robot):
    k = robot["top_speed_mps"] / 7.0
    lv, rv = left * k, right * k
    return (lv + rv) / 2.0, (rv - lv) / robot["wheel_base_m"]


class Peer:
    def __init__(self, domain, ns):
        self.dp = DomainParticipant(domain)
        # A reliable reader of the reliable writers (what a default `ros2 topic echo` is).
        rq = Qos(Policy.Reliability.Reliable(1), Policy.History.KeepLast(4))
        self.readers, self.types = {}, {}
        for name, ty in [("disparity", Image), ("camera_info", CameraInfo),
                         ("cmd_vel", Twist), ("status", String)]:
            self.readers[name] = DataReader(self.dp, Topic(self.dp, f"rt{ns}/{name}", ty), qos=rq)
            self.types[name] = ty
        # XCDR1 (plain CDR), the encoding ROS 2's middlewares and RustDDS speak.
        wq = Qos(Policy.Reliability.Reliable(1), Policy.History.KeepLast(1),
                 Policy.DataRepresentation(use_cdrv0_representation=True))
        self.cmd_in = DataWriter(self.dp, Topic(self.dp, f"rt{ns}/cmd_vel_in", Twist), qos=wq)
        self.mode = DataWriter(self.dp, Topic(self.dp, f"rt{ns}/mode", String), qos=wq)

    def take(self, name):
        # Only samples with data (not a writer's disposal or loss of liveliness).
        return [m for m in self.readers[name].take(N=16) if isinstance(m, self.types[name])]

    def wait(self, name, timeout, pred=lambda m: True, during=None):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if during:
                during()
            for m in self.take(name):
                if pred(m):
                    return m
            time.sleep(0.05)
        return None


def main():
    exe = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else "target/release/stereopilot")
    domain = 100 + os.getpid() % 100
    ns = f"/check_{os.getpid()}"
    began = time.monotonic()
    p = subprocess.Popen(
        [exe, "sim", "--world", "blank-wall", "--seconds", "40", "--ros2",
         "--ros2-domain", str(domain), "--ros2-namespace", ns],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        for line in p.stderr:
            if line.startswith("ros2: node"):
                break
        else:
            raise SystemExit("ros2 check FAILED: sim never said the node started")
        peer = Peer(domain, ns)

        img = peer.wait("disparity", 20)
        check(img is not None, f"a disparity image on rt{ns}/disparity within 20 s")
        found = time.monotonic() - began
        check((img.width, img.height) == (320, 240), f"320x240, got {img.width}x{img.height}")
        check(img.encoding == "32FC1", f"encoding 32FC1, got {img.encoding}")
        check(img.is_bigendian == 0 and img.step == 4 * img.width, f"step {img.step}")
        check(len(img.data) == img.step * img.height, f"data length {len(img.data)}")
        check(img.header.frame_id == "camera", f"frame_id {img.header.frame_id}")
        check(img.header.stamp.sec > 1_600_000_000, "the stamp is wall-clock time")
        d = np.frombuffer(bytes(img.data), dtype="<f4")
        nan = np.isnan(d)
        check(nan.any(), "invalid pixels are NaN (the blank wall has many)")
        check(not (d == -1.0).any(), "no -1 (INVALID) left in the image")
        finite = d[~nan]
        check(finite.size > 0 and finite.min() >= 0 and finite.max() < 64,
              f"valid disparities in 0..64, got {finite.min()}..{finite.max()}")
        print(f"disparity: {img.width}x{img.height} {img.encoding}, {nan.mean():.0%} NaN, "
              f"first after {found:.1f} s")

        info = peer.wait("camera_info", 5)
        check(info is not None, "a camera_info")
        check((info.width, info.height) == (320, 240), "camera_info size")
        check(abs(info.k[0] - 277.128) < 0.01 and info.k[8] == 1.0, f"focal {info.k[0]}")

        def consistent(status, twists):
            robot = status["robot"]
            v, w = twist_of(status["left"], status["right"], robot)
            return any(abs(tw.linear.x - v) < 1e-9 and abs(tw.angular.z - w) < 1e-9 for tw in twists)

        def gather(seconds, during=None):
            statuses, twists = [], []
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                if during:
                    during()
                statuses += [json.loads(s.data) for s in peer.take("status")]
                twists += peer.take("cmd_vel")
                time.sleep(0.05)
            return statuses, twists

        statuses, twists = gather(2.0)
        check(statuses and twists, f"status ({len(statuses)}) and cmd_vel ({len(twists)})")
        auto = [s for s in statuses if s["mode"] == "auto" and s["health"] == "running"]
        check(auto, f"the robot drives itself at first: {statuses[-1]}")
        check(any(consistent(s, twists) for s in auto),
              f"cmd_vel is the model's velocity of the sent levels: {auto[-1]}, {twists[-3:]}")
        print(f"auto: {len(statuses)} statuses, {len(twists)} twists, last {auto[-1]['label']} "
              f"({auto[-1]['left']}, {auto[-1]['right']}) = {twists[-1].linear.x:.3f} m/s, "
              f"{twists[-1].angular.z:.3f} rad/s")

        back = Twist(Vector3(-0.2, 0.0, 0.0), Vector3(0.0, 0.0, 0.0))
        statuses, twists = gather(3.0, during=lambda: peer.cmd_in.write(back))
        manual = [s for s in statuses if s["mode"] == "manual" and s["label"] == "manual"]
        check(manual, f"our Twist switches the robot to manual: {statuses[-3:]}")
        check(all((s["left"], s["right"]) == (-6, -6) for s in manual[1:]),
              f"-0.2 m/s is level -6 on both wheels: {manual[-1]}")
        check(any(abs(tw.linear.x + 6 * 0.25 / 7) < 1e-9 for tw in twists),
              "cmd_vel reverses at the Twist's speed")
        check(manual[-1]["twists_in"] > 10, f"the node counts the Twists: {manual[-1]}")
        print(f"manual: {len(manual)} statuses say manual at (-6, -6), "
              f"{manual[-1]['twists_in']} twists in")

        stopped = peer.wait("status", 3, lambda s: (lambda j: j["mode"] == "manual"
                                                    and j["expired"] and j["label"] == "stop")(json.loads(s.data)))
        check(stopped is not None, "silence: the manual command expires and the robot stops")
        handed = peer.wait("status", 5, lambda s: json.loads(s.data)["mode"] == "auto",
                           during=lambda: peer.mode.write(String("auto")))
        check(handed is not None, "`auto` on the mode topic gives the robot back to the decider")
        print("expiry stops it; the mode topic gives it back")

        p.send_signal(signal.SIGINT)
        err = p.stderr.read()
        check(p.wait(20) == 0, f"sim ends cleanly on SIGINT: {err[-500:]}")
        m = re.search(r"ros2: (\d+) frames \((\d+) dropped\), ([\d.]+) ms per frame on the loop's "
                      r"thread \(slowest ([\d.]+) ms\), ([\d.]+) ms publishing", err)
        check(m, f"sim says what the node cost: {err[-500:]}")
        print(f"cost: {m.group(0)}")
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    print(f"ros2 checks: OK ({time.monotonic() - began:.1f} s)")


if __name__ == "__main__":
    main()
