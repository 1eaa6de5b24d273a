"""The engine's log without any domain package, and scene decorators registered as plugins."""
from __future__ import annotations

import numpy as np
import pytest

from quadform import plugins
from quadform.mcaplog import McapLogError, McapSink, load_mcap, read_mcap
from tests.support.mcap import bodies, run


@pytest.fixture
def no_scene_plugins(monkeypatch):
    """No scene decorator registered: the paper's entry point (installed in the venv) hidden."""
    real = plugins._scan
    monkeypatch.setattr(plugins, "_scan", lambda: [r for r in real() if r.group != plugins.SCENE])
    plugins.refresh()
    assert plugins.names(plugins.SCENE) == {}
    yield
    monkeypatch.undo()
    plugins.refresh()


def test_a_body_without_any_decorator_gives_a_valid_log(tmp_path, no_scene_plugins):
    from quadform.mcaplog.layout import build_layout
    from quadform.mcaplog.plot import plot_result

    built = bodies()
    path = str(tmp_path / "bodies.mcap")
    res = run(built, {"blocks": {"car": "body", "goal": "marker"}}, [McapSink(path)], t_stop=0.5)
    log = read_mcap(path)
    assert not log.truncated and log.outcome["status"] == "ok"
    assert list(log.topics) == ["/car", "/goal", "/tf", "/scene/models", "/scene/paths"]  # nothing dynamic
    assert not any(t.startswith("/formation") for t in log.topics)
    assert log.topics["/tf"].messages == 16 and log.topics["/scene/models"].messages == 1
    back = load_mcap(path)
    assert back.data.tobytes() == res.data.tobytes() and back.t.tobytes() == res.t.tobytes()
    layout = build_layout(back.signals, back.meta)
    assert set(layout["configById"]) == {"3D!scene", "Plot!euler"}
    pngs = [p.rsplit("/", 1)[-1] for p in plot_result(back, tmp_path / "figs")]
    assert pngs == ["trajectories_3d.png", "signals_car.png", "signals_goal.png"]


class Speedometer:
    """A decorator of another domain: ``/speed/<block>`` for every scalar ``v`` [m/s]."""

    name = "speedometer"

    def __init__(self, width: int = 2) -> None:
        self.width = width

    def bind(self, scene):
        from quadform.mcaplog import schemas
        from quadform.mcaplog.cast import Decoration, RowTopic

        cols = [(b, scene.columns(f"{b}.v", 1, ("m/s",))) for b in scene.blocks]
        cols = [(b, c[0]) for b, c in cols if c]
        if not cols:
            return None
        data = schemas.doubles_descriptor_set("demo.Speed", ("v", "kmh"))
        topics = [RowTopic(f"/speed/{b}", "demo.Speed", data, schemas.fixed_fields([2 * j, 2 * j + 1]), {"block": b})
                  for j, (b, _) in enumerate(cols)]
        width = self.width

        def values(rows):
            out = np.empty((rows.shape[0], width * len(cols)))
            for j, (_, c) in enumerate(cols):
                out[:, 2 * j], out[:, 2 * j + 1] = rows[:, c], 3.6 * rows[:, c]
            return out
        return Decoration(topics=topics, values=values)


def test_a_registered_decorator_adds_its_topics(tmp_path, no_scene_plugins):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    plugins.register(plugins.SCENE, "speedometer", Speedometer)  # a class: instantiated by the engine
    try:
        path = str(tmp_path / "speed.mcap")
        res = run(bodies(), {}, [McapSink(path, scene=False)], t_stop=0.1)
        with open(path, "rb") as f:
            got = [(ch.topic, msg.log_time, dec.v, dec.kmh) for _, ch, msg, dec in
                   make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/speed/car"])]
        assert [g[1] for g in got] == [int(round(t * 1e9)) for t in res.t]
        assert all(v == 1.0 and kmh == 3.6 for _, _, v, kmh in got)
        assert read_mcap(path).topics["/speed/car"].schema == "demo.Speed"
        with pytest.raises(McapLogError, match=r"'speedometer': values gave shape \(0, 3\), its topics need \(0, 2\)"):
            run(bodies(), {}, [McapSink(str(tmp_path / "bad.mcap"), decorators=[Speedometer(width=3)])], t_stop=0.01)
    finally:
        plugins.unregister(plugins.SCENE, "speedometer")


def test_a_registered_object_without_bind_is_a_clear_error(tmp_path, no_scene_plugins):
    plugins.register(plugins.SCENE, "broken", object())
    try:
        with pytest.raises(McapLogError, match="quadform.scene 'broken' is <object.*no bind"):
            run(bodies(), {}, [McapSink(str(tmp_path / "x.mcap"))], t_stop=0.01)
        plugins.register(plugins.SCENE, "broken", "no_such_module_here:Scene")
        with pytest.raises(McapLogError, match="cannot import module 'no_such_module_here'"):
            run(bodies(), {}, [McapSink(str(tmp_path / "x.mcap"))], t_stop=0.01)
    finally:
        plugins.unregister(plugins.SCENE, "broken")
