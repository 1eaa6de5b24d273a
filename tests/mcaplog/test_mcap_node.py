"""Foxglove's own TypeScript reader (@mcap/core + @mcap/support) opens a log, checks every CRC and
decodes every message (our quadform.* protobuf messages and the Foxglove ones).

npm packages are installed once into tests/.node/ (git-ignored). Skipped when node or npm is
missing, or when the npm registry cannot be reached.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

from quadform.mcaplog import McapSink, read_mcap
from tests.support.mcap import TESTS, formation, run

NODE_DIR = os.path.join(TESTS, ".node")
PACKAGES = ["@mcap/core@^2.2", "@mcap/support@^1.1"]

CHECK_MJS = r"""
import { open } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers, protobufFromBinaryDescriptor } from "@mcap/support";

const path = process.argv[2];
const decompressHandlers = await loadDecompressHandlers();
const fh = await open(path, "r");
const readable = {
  size: async () => BigInt((await fh.stat()).size),
  read: async (offset, size) => {
    const buf = Buffer.alloc(Number(size));
    await fh.read(buf, 0, Number(size), Number(offset));
    return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
  },
};
// 1. the whole file through the stream reader, every chunk and data-section CRC checked
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true, includeChunks: true });
const all = await fh.readFile();
stream.append(new Uint8Array(all.buffer, all.byteOffset, all.byteLength));
const recordTypes = {};
let rec;
while ((rec = stream.nextRecord()) !== undefined) recordTypes[rec.type] = (recordTypes[rec.type] ?? 0) + 1;
// 2. the indexed reader: decode every message with the protobuf schema of its channel
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const types = new Map();
const topics = {};
for await (const msg of reader.readMessages({ validateCrcs: true })) {
  const ch = reader.channelsById.get(msg.channelId);
  const schema = reader.schemasById.get(ch.schemaId);
  let type = types.get(schema.id);
  if (type === undefined) {
    type = protobufFromBinaryDescriptor(schema.data).lookupType(schema.name);
    types.set(schema.id, type);
  }
  const obj = type.toObject(type.decode(msg.data), { longs: String, defaults: true });
  const t = (topics[ch.topic] ??= { schema: schema.name, encoding: ch.messageEncoding, count: 0, first: obj, last: null,
                                    firstLogTime: msg.logTime, metadata: Object.fromEntries(ch.metadata) });
  t.count += 1;
  t.last = obj;
}
const metadata = {};
for await (const m of reader.readMetadata()) metadata[m.name] = Object.fromEntries(m.metadata);
const attachments = [];
for await (const a of reader.readAttachments({ validateCrcs: true })) attachments.push(a.name);
await fh.close();
const jsonSafe = (k, v) => (typeof v === "bigint" ? v.toString() : v);
process.stdout.write(JSON.stringify({ done: stream.done(), recordTypes, library: reader.header.library,
  messageCount: reader.statistics?.messageCount, topics, metadata, attachments }, jsonSafe));
"""


@pytest.fixture(scope="module")
def node_reader():
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node/npm not found: the TypeScript @mcap/core reader check needs Node.js and npm")
    os.makedirs(NODE_DIR, exist_ok=True)
    if not all(os.path.isdir(os.path.join(NODE_DIR, "node_modules", "@mcap", p)) for p in ("core", "support")):
        with open(os.path.join(NODE_DIR, "package.json"), "w") as f:
            json.dump({"name": "quadform-mcap-check", "private": True, "type": "module"}, f)
        r = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--silent", *PACKAGES], cwd=NODE_DIR,
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            pytest.skip(f"npm install {' '.join(PACKAGES)} failed (registry unreachable?): {r.stderr.strip()[-300:]}")
    script = os.path.join(NODE_DIR, "check.mjs")
    with open(script, "w") as f:
        f.write(CHECK_MJS)

    def read(path: str) -> dict:
        r = subprocess.run([node, script, path], cwd=NODE_DIR, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    return read


def test_typescript_reader_validates_and_decodes(tmp_path, node_reader):
    path = str(tmp_path / "run.mcap")
    built, meta = formation()
    res = run(built, meta, [McapSink(path, chunk_size=128 * 1024)], t_stop=1.0)
    out = node_reader(path)
    assert out["done"] is True  # the stream reader reached the footer with every CRC valid
    assert out["recordTypes"]["Chunk"] > 1 and out["recordTypes"]["Footer"] == 1
    topics = out["topics"]
    n = res.t.size
    expect = {"/plant1": ("quadform.Quadrotor", n), "/sat1": ("quadform.ThrustSaturation", n), "/leader": ("quadform.LeaderExpr", n),
              "/F1": ("quadform.Constant_2", n), "/formation/R2": ("quadform.FormationSafety", n),
              "/tf": ("foxglove.FrameTransforms", 31), "/scene/dynamic": ("foxglove.SceneUpdate", 31),
              "/scene/models": ("foxglove.SceneUpdate", 2), "/scene/paths": ("foxglove.SceneUpdate", 2)}
    for topic, (schema, count) in expect.items():
        assert (topics[topic]["schema"], topics[topic]["count"]) == (schema, count), topic
        assert topics[topic]["encoding"] == "protobuf"
    log = read_mcap(path)
    assert {t: v["count"] for t, v in topics.items()} == {t: v.messages for t, v in log.topics.items()}
    assert int(out["messageCount"]) == out["recordTypes"]["Message"] == sum(v.messages for v in log.topics.values())
    # decoded values are the run's values (protobufjs, with the schema in the file)
    for which, r in (("first", 0), ("last", -1)):
        plant = topics["/plant1"][which]
        assert plant["t"] == res.t[r] and sorted(plant) == ["dq", "p", "q", "t", "v"]
        for port in ("p", "v", "q", "dq"):
            assert [plant[port][c] for c in "xyz"] == list(res[f"plant1.{port}"][r]), port
        assert topics["/sat1"][which] == {"t": res.t[r], "u": res["sat1.u"][r], "saturated": res["sat1.saturated"][r]}
        assert topics["/leader"][which]["psi"] == res["leader.psi"][r]
    assert topics["/plant1"]["metadata"]["unit.p"] == "m" and topics["/plant1"]["firstLogTime"] == "0"
    tf = topics["/tf"]["last"]["transforms"]
    assert [x["child_frame_id"] for x in tf] == ["plant1", "plant2", "leader"] and tf[0]["parent_frame_id"] == "world"
    ents = {e["id"]: e for e in topics["/scene/dynamic"]["last"]["entities"]}
    assert set(ents) == {"link/R1", "link/R2", "thrust/plant1", "thrust/plant2"}
    assert ents["thrust/plant1"]["arrows"][0]["shaft_length"] == pytest.approx(res["sat1.u"][-1] * 0.02)
    assert out["metadata"]["quadform.outcome"]["status"] == "ok"
    assert set(out["attachments"]) == {"formation_example.yaml", "params.json", "guards.json", "summary.json"}
