#!/usr/bin/env python3
"""A Foxglove WebSocket client that subscribes to every channel and reads until the server
goes away, for scripts/loop-bench.sh (the worst case for the live server: all of it sent).

    .venv/bin/python tools/foxglove_subscribe.py ws://127.0.0.1:8765
"""
import asyncio
import json
import sys

import websockets


async def main(url):
    for _ in range(200):
        try:
            ws = await websockets.connect(
                url, subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            await asyncio.sleep(0.05)
    else:
        raise SystemExit(f"no server at {url}")
    n, subscribed = 0, set()
    try:
        async for msg in ws:
            if isinstance(msg, str):
                m = json.loads(msg)
                if m.get("op") == "advertise":
                    new = [c["id"] for c in m["channels"] if c["id"] not in subscribed]
                    subscribed.update(new)
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c, "channelId": c} for c in new]}))
            else:
                n += 1
    except websockets.ConnectionClosed:
        pass
    print(f"subscriber: {n} messages on {len(subscribed)} channels", file=sys.stderr)


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1]))
