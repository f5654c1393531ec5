#!/usr/bin/env python3
"""The Foxglove outputs of a stereopilot binary, checked by independent readers.

    .venv/bin/python tools/foxglove_check.py target/release/stereopilot

1. `sim --mcap` (with `--record` beside it): the MCAP file is read with the `mcap` package
   (not the SDK that wrote it): its channels and schemas, its message counts (one of each
   per frame), and the images of one frame, decoded with a protobuf parser written here,
   equal the PNGs of the recording of the same run; the JSON channels' schemas keep to what
   Foxglove-compatible viewers parse, and declare every field of a decision.
2. `run --replay FILE.mcap --record DIR`: the replayed pairs equal the recorded ones.
3. `sim --foxglove 127.0.0.1:0`: a `websockets` client speaking the Foxglove WebSocket
   protocol (offered as foxglove.websocket.v1 and foxglove.sdk.v1, its name in the SDK's
   server) sees every channel advertised, subscribes to three and gets their messages.
"""
import asyncio
import csv
import json
import os
import re
import signal
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import websockets
from mcap.reader import make_reader

FRAME_TOPICS = ["/left", "/right", "/disparity", "/decision", "/motor"]
SCHEMAS = {
    "/left": "foxglove.RawImage",
    "/right": "foxglove.RawImage",
    "/disparity": "foxglove.RawImage",
    "/decision": "stereopilot.Decision",
    "/motor": "stereopilot.Motor",
    "/status": "stereopilot.Status",
    "/tf": "foxglove.FrameTransform",
    "/world": "foxglove.SceneUpdate",
    "/memory": "foxglove.Grid",
}


def protobuf_fields(buf: bytes) -> dict:
    """Top-level fields of a protobuf message: {number: value} (last one wins)."""
    out, i = {}, 0

    def varint():
        nonlocal i
        v, shift = 0, 0
        while True:
            b = buf[i]
            i += 1
            v |= (b & 0x7F) << shift
            shift += 7
            if b < 0x80:
                return v

    while i < len(buf):
        key = varint()
        field, wire = key >> 3, key & 7
        if wire == 0:
            out[field] = varint()
        elif wire == 1:
            out[field] = buf[i:i + 8]
            i += 8
        elif wire == 2:
            n = varint()
            out[field] = buf[i:i + n]
            i += n
        elif wire == 5:
            out[field] = struct.unpack("<I", buf[i:i + 4])[0]
            i += 4
        else:
            raise ValueError(f"wire type {wire}")
    return out


def raw_image(data: bytes):
    """foxglove.RawImage: width 2, height 3, encoding 4, step 5, data 6."""
    f = protobuf_fields(data)
    w, h, step = f[2], f[3], f[5]
    return f[4].decode(), np.frombuffer(f[6], np.uint8).reshape(h, step)[:, :w]


def check(cond, what):
    if not cond:
        raise SystemExit(f"FAIL: {what}")


def read_mcap(path: Path):
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = {t: summary.schemas[c.schema_id] for t, c in channels.items()}
        counts = {
            summary.channels[cid].topic: n
            for cid, n in summary.statistics.channel_message_counts.items()
        }
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    return channels, schemas, counts, meta


def viewer_schema(schema: dict, where: str):
    """A JSON schema in the subset Foxglove-compatible viewers (Foxglove Studio, Lichtblick)
    turn into datatypes: an object with properties, each with one type, objects with their
    properties and arrays with their items. They refuse a channel otherwise (a type list
    such as ["number", "null"] is "Unsupported type") and show none of its messages."""
    check(schema.get("type") == "object" and isinstance(schema.get("properties"), dict),
          f"{where}: an object with properties")
    for name, field in schema["properties"].items():
        kind = field.get("type")
        check(kind in ("boolean", "string", "number", "integer", "object", "array"),
              f"{where}.{name}: one type a viewer parses, not {kind!r}")
        if kind == "object":
            viewer_schema(field, f"{where}.{name}")
        elif kind == "array":
            items = field.get("items", {})
            check(items.get("type") in ("boolean", "string", "number", "integer", "object"),
                  f"{where}.{name}: items of one type a viewer parses, not {items.get('type')!r}")
            if items["type"] == "object":
                viewer_schema(items, f"{where}.{name}[]")


def recorded_pairs(folder: Path):
    with (folder / "frames.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    return [(folder / r["left"], folder / r["right"]) for r in rows]


def gray(path: Path):
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)


def recording(exe: str, tmp: Path) -> Path:
    mcap_path, rec = tmp / "sim.mcap", tmp / "rec"
    subprocess.run(
        [exe, "sim", "--world", "room", "--seconds", "3", "--fps", "10",
         "--mcap", str(mcap_path), "--record", str(rec)],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=120,
    )
    check(not Path(str(mcap_path) + ".partial").exists(), "the .partial file is renamed")
    channels, schemas, counts, meta = read_mcap(mcap_path)
    for topic, name in SCHEMAS.items():
        check(topic in channels, f"channel {topic} in {sorted(channels)}")
        check(schemas[topic].name == name, f"{topic} has schema {schemas[topic].name}, not {name}")
    for topic in ("/decision", "/motor", "/status"):
        check(schemas[topic].encoding == "jsonschema", f"{topic}'s schema is a JSON schema")
        viewer_schema(json.loads(schemas[topic].data), topic)
    check(channels["/left"].message_encoding == "protobuf", "images are protobuf")
    check(channels["/decision"].message_encoding == "json", "the decision is JSON")
    pairs = recorded_pairs(rec)
    frames = len(pairs)
    check(frames >= 25, f"{frames} frames recorded")
    for t in FRAME_TOPICS:
        check(counts.get(t) == frames, f"{t}: {counts.get(t)} messages for {frames} frames")
    check(counts.get("/tf") == 2 * frames, f"/tf: two transforms a frame ({counts.get('/tf')})")
    check(counts.get("/memory") == frames, f"/memory: one grid a frame ({counts.get('/memory')})")
    check(1 <= counts.get("/world", 0) <= frames, "/world published")
    check("time_base_ns" in meta.get("stereopilot", {}), "the time base is in the metadata")

    k = frames // 2
    with mcap_path.open("rb") as f:
        seen = {"/left": [], "/right": []}
        decisions = []
        for _, channel, message in make_reader(f).iter_messages(topics=["/left", "/right", "/decision"]):
            if channel.topic == "/decision":
                decisions.append(json.loads(message.data))
            else:
                seen[channel.topic].append(message.data)
    for side, i in (("/left", 0), ("/right", 1)):
        enc, img = raw_image(seen[side][k])
        check(enc == "mono8", f"{side} is mono8")
        want = gray(pairs[k][i])
        check(img.shape == want.shape and np.array_equal(img, want),
              f"{side} of frame {k} equals {pairs[k][i].name}")
    d = decisions[k]
    for key in ("label", "decision", "reason", "speeds", "sent", "regions", "match_ms"):
        check(key in d, f"the decision has {key}: {sorted(d)}")
    check(len(d["regions"]) >= 3 and "near" in d["regions"][0], "per-region statistics")
    declared = json.loads(schemas["/decision"].data)["properties"]
    check(set(d) <= set(declared), f"every field of the decision is in its schema: {sorted(set(d) - set(declared))}")
    region = declared["regions"]["items"]["properties"]
    check(set(d["regions"][0]) <= set(region), f"every field of a region is in the schema: {sorted(set(d['regions'][0]) - set(region))}")
    print(f"mcap: {len(channels)} channels, {frames} frames, frame {k}'s pair equals the recording")
    return mcap_path, rec


def replay(exe: str, tmp: Path, mcap_path: Path, rec: Path):
    out = tmp / "replayed"
    subprocess.run(
        [exe, "run", "--replay", str(mcap_path), "--motor", "dry-run", "--pace", "fastest",
         "--quiet", "--record", str(out)],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=120,
    )
    a, b = recorded_pairs(rec), recorded_pairs(out)
    check(len(a) == len(b), f"replayed {len(b)} pairs of {len(a)}")
    for (l1, r1), (l2, r2) in zip(a, b):
        check(np.array_equal(gray(l1), gray(l2)) and np.array_equal(gray(r1), gray(r2)),
              f"replayed pair {l2.name} equals {l1.name}")
    print(f"replay: {len(b)} pairs, all equal to the recording")


async def live_client(url: str):
    # The protocol's original name and the SDK's (since 0.30 its server accepts only
    # foxglove.sdk.v1 and .v1.1, the same messages; current Foxglove apps offer both).
    offered = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
    async with websockets.connect(url, subprotocols=offered) as ws:
        check(ws.subprotocol in offered, f"subprotocol negotiated: {ws.subprotocol}")
        channels = {}
        while not all(t in channels for t in FRAME_TOPICS):
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if msg.get("op") == "advertise":
                for c in msg["channels"]:
                    channels[c["topic"]] = c
        for topic, name in SCHEMAS.items():
            if topic in channels:
                check(channels[topic]["schemaName"] == name, f"{topic} advertised as {name}")
        wanted = {1: "/decision", 2: "/left", 3: "/tf"}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": channels[t]["id"]} for i, t in wanted.items()]}))
        got = {}
        while len(got) < len(wanted):
            msg = await asyncio.wait_for(ws.recv(), 10)
            if isinstance(msg, bytes) and msg[0] == 1:
                sub, _ = struct.unpack("<IQ", msg[1:13])
                got.setdefault(wanted[sub], msg[13:])
        d = json.loads(got["/decision"])
        check("label" in d and "speeds" in d, "a decision arrived")
        enc, img = raw_image(got["/left"])
        check(enc == "mono8" and img.size > 0, "a left image arrived")
        return sorted(channels)


def live(exe: str):
    p = subprocess.Popen(
        [exe, "sim", "--world", "room", "--seconds", "60", "--foxglove", "127.0.0.1:0"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        url = None
        for line in p.stderr:
            m = re.search(r"live on (ws://\S+)", line)
            if m:
                url = m.group(1)
                break
        check(url, "the live address is printed")
        topics = asyncio.run(live_client(url))
        print(f"live: {url}, {len(topics)} channels advertised, subscriptions deliver")
        p.send_signal(signal.SIGINT)
        check(p.wait(20) == 0, "sim ends cleanly on SIGINT")
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def main():
    exe = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else "target/release/stereopilot")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        mcap_path, rec = recording(exe, tmp)
        replay(exe, tmp, mcap_path, rec)
    live(exe)
    print("foxglove checks: OK")


if __name__ == "__main__":
    main()
