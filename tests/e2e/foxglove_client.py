"""A third-party Foxglove WebSocket client (Python `websockets`): connects with the given
subprotocol (foxglove.sdk.v1, as the Foxglove SDK names the protocol, or foxglove.websocket.v1,
as @foxglove/ws-protocol, older Foxglove Studio and Lichtblick do), subscribes to every
advertised channel, decodes each message with the protobuf schema the server advertised, and
prints per-topic counts (and the subprotocol the server chose) as JSON.

  python foxglove_client.py ws://127.0.0.1:8765 SECONDS [SUBPROTOCOL]
"""
import asyncio, base64, json, struct, sys, time

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


async def main(url, seconds, protocol):
    out = {"advertised": {}, "decoded": {}, "failed": {}, "server": None, "subprotocol": None}
    classes, topics = {}, {}
    async with websockets.connect(url, subprotocols=[protocol], max_size=None) as ws:
        out["subprotocol"] = ws.subprotocol
        deadline = time.monotonic() + seconds
        next_sub = 1
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.05, deadline - time.monotonic()))
            except asyncio.TimeoutError:
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "serverInfo":
                    out["server"] = msg.get("name")
                elif msg.get("op") == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        assert ch["encoding"] == "protobuf", ch
                        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch["schema"]))
                        pool = descriptor_pool.DescriptorPool()
                        for f in fds.file:
                            pool.Add(f)
                        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(ch["schemaName"]))
                        classes[next_sub] = cls
                        topics[next_sub] = ch["topic"]
                        out["advertised"][ch["topic"]] = ch["schemaName"]
                        subs.append({"id": next_sub, "channelId": ch["id"]})
                        next_sub += 1
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            else:
                if frame[0] != 0x01:
                    continue
                sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                topic = topics.get(sub_id, "?")
                try:
                    classes[sub_id].FromString(frame[13:])
                    out["decoded"][topic] = out["decoded"].get(topic, 0) + 1
                except Exception:
                    out["failed"][topic] = out["failed"].get(topic, 0) + 1
    print(json.dumps(out))


asyncio.run(main(sys.argv[1], float(sys.argv[2]), sys.argv[3] if len(sys.argv) > 3 else "foxglove.sdk.v1"))
