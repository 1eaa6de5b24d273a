"""SSP import of hand-written archives (as other tools write them, no quadform annotations):
nested systems, unit conversion and linear transformation, parameter sets (.ssv, inline, with a
prefix), parameter mappings (.ssm), the default experiment; and the errors (exit 2, one line)."""
from __future__ import annotations

import zipfile

import numpy as np
import pytest
import yaml

import quadform
from quadform.ssp import load
from tests.support.cli import one_error_line
from tests.support.cli import quadform as cli

from .conftest import SSM, SSV, make_ssp, ssd

FMUS = {"resources/tunable.fmu": "@tunable_fmi2.fmu", "resources/typesdemo.fmu": "@typesdemo_fmi2.fmu"}

NESTED = ssd("""\
  <ssd:System name="root">
    <ssd:Connectors>
      <ssd:Connector name="probe" kind="output"><ssc:Real unit="%"/></ssd:Connector>
    </ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/stage.ssv" prefix="stage."/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="src" source="resources/tunable.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="1"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/src.ssv">
            <ssd:ParameterMapping source="resources/src.ssm"/>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:System name="stage">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="%"/></ssd:Connector>
          <ssd:Connector name="out" kind="output"><ssc:Real unit="%"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="inline">
                <ssv:Parameters>
                  <ssv:Parameter name="demo.label"><ssv:String value="inline"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
        <ssd:Elements>
          <ssd:Component name="demo" source="resources/typesdemo.fmu">
            <ssd:Connectors>
              <ssd:Connector name="real_in" kind="input"><ssc:Real unit="%"/></ssd:Connector>
              <ssd:Connector name="int_in" kind="input"><ssc:Integer/></ssd:Connector>
              <ssd:Connector name="real_out" kind="output"><ssc:Real unit="%"/></ssd:Connector>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="u" endElement="demo" endConnector="real_in"/>
          <ssd:Connection startElement="demo" startConnector="real_out" endConnector="out"/>
        </ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="src" startConnector="y" endElement="stage" endConnector="u">
        <ssc:LinearTransformation factor="2" offset="1"/>
      </ssd:Connection>
      <ssd:Connection startElement="stage" startConnector="out" endConnector="probe"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="1"><ssc:BaseUnit/></ssc:Unit>
    <ssc:Unit name="%"><ssc:BaseUnit factor="0.01"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
""")
FILES = {
    "SystemStructure.ssd": NESTED,
    "resources/src.ssv": SSV.format(body='    <ssv:Parameter name="gain"><ssv:Real value="1.0"/></ssv:Parameter>\n'
                                        '    <ssv:Parameter name="offset"><ssv:Real value="0.25"/></ssv:Parameter>\n'
                                        '    <ssv:Parameter name="b"><ssv:Real value="12" unit="1/min"/></ssv:Parameter>\n'
                                  ).replace("</ssv:Parameters>\n", '</ssv:Parameters>\n  <ssv:Units xmlns:ssc="http://ssp-standard.org/'
                                            'SSP1/SystemStructureCommon">\n    <ssc:Unit name="1/min"><ssc:BaseUnit s="-1" '
                                            'factor="0.016666666666666666"/></ssc:Unit>\n    <ssc:Unit name="1/s"><ssc:BaseUnit '
                                            's="-1"/></ssc:Unit>\n  </ssv:Units>\n'),
    "resources/src.ssm": SSM.format(body='  <ssm:MappingEntry source="gain" target="k"><ssc:LinearTransformation factor="0.5"/>'
                                        '</ssm:MappingEntry>\n'),
    "resources/stage.ssv": SSV.format(body='    <ssv:Parameter name="demo.bool_in"><ssv:Boolean value="true"/></ssv:Parameter>\n'
                                          '    <ssv:Parameter name="demo.enum_in"><ssv:Enumeration value="Slow"/></ssv:Parameter>\n'),
}


def test_nested_system_conversion_and_parameters(tmp_path):
    ssp = make_ssp(tmp_path / "hand.ssp", FILES, FMUS)
    p = cli(["ssp", "import", ssp, "-o", tmp_path / "hand.yaml"])
    assert p.returncode == 0, p.stderr
    doc = yaml.safe_load((tmp_path / "hand.yaml").read_text())
    assert doc["time"] == {"stop": 0.5, "step": 0.001}
    stage = doc["subsystems"]["stage"]
    assert stage["inputs"] == {"u": ["demo.real_in"]} and stage["outputs"] == {"out": "demo.real_out"}
    demo = stage["blocks"]["demo"]["params"]
    assert demo["port_map"] == {"inputs": {"real_in": "real_in"}, "outputs": {"real_out": "real_out"}}  # int_in: undriven
    assert demo["parameters"] == {"bool_in": True, "enum_in": "Slow", "label": "inline"}
    assert doc["blocks"]["src"]["params"]["parameters"] == {"k": 0.5, "offset": 0.25, "b": pytest.approx(0.2, rel=1e-15)}
    assert doc["blocks"]["src"]["params"]["kind"] == "cs" and "kind" not in demo
    # 1 -> % is a factor 100, then the transformation 2 x + 1
    assert doc["blocks"]["stage_u_lt"]["params"] == {"factor": 200.0, "offset": 1.0, "unit_in": "1", "unit_out": "1"}
    assert doc["connections"] == ["stage_u_lt.y -> stage.u", "src.y -> stage_u_lt.u"] or \
        sorted(doc["connections"]) == ["src.y -> stage_u_lt.u", "stage_u_lt.y -> stage.u"]
    res = quadform.run(load(ssp))
    assert res.meta["engine"] == "compiled"
    assert np.array_equal(res["stage.demo.real_out"], 200.0 * res["src.y"] + 1.0)
    assert res.t[-1] == 0.5
    p = cli(["run", ssp, "--quiet"])
    assert p.returncode == 0, p.stderr


def _edit(files: dict, old: str, new: str) -> dict:
    assert old in files["SystemStructure.ssd"]
    return {**files, "SystemStructure.ssd": files["SystemStructure.ssd"].replace(old, new)}


def _line_of(text: str, needle: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if needle in ln)


@pytest.mark.parametrize("case", ["signal_dictionary", "map_transformation", "component_type", "inout", "parameter_link"])
def test_unsupported_element_is_one_located_line(tmp_path, case):
    conn = '<ssd:Connection startElement="src" startConnector="y" endElement="stage" endConnector="u">'
    files = {
        "signal_dictionary": _edit(FILES, "  </ssd:System>\n  <ssd:Units>",
                                   '    <ssd:SignalDictionaries>\n      <ssd:SignalDictionary name="bus" source="bus.ssb"/>\n'
                                   '    </ssd:SignalDictionaries>\n  </ssd:System>\n  <ssd:Units>'),
        "map_transformation": _edit(FILES, '<ssc:LinearTransformation factor="2" offset="1"/>',
                                    '<ssc:IntegerMappingTransformation>\n<ssc:MapEntry source="1" target="2"/>\n'
                                    '</ssc:IntegerMappingTransformation>'),
        "component_type": _edit(FILES, '<ssd:Component name="src" source',
                                '<ssd:Component name="src" type="application/x-ssp-package" source'),
        "inout": _edit(FILES, '<ssd:Connector name="y" kind="output">', '<ssd:Connector name="y" kind="inout">'),
        "parameter_link": _edit(_edit(FILES, 'startConnector="y" endElement="stage"', 'startConnector="k" endElement="stage"'),
                                '<ssd:Connector name="y" kind="output"><ssc:Real unit="1"/></ssd:Connector>',
                                '<ssd:Connector name="y" kind="output"><ssc:Real unit="1"/></ssd:Connector>\n'
                                '          <ssd:Connector name="k" kind="parameter"><ssc:Real/></ssd:Connector>'),
    }[case]
    text = files["SystemStructure.ssd"]
    element, needle, below = {"signal_dictionary": ("ssd:SignalDictionaries", "<ssd:SignalDictionaries>", 0),
                              "map_transformation": ("ssc:IntegerMappingTransformation", conn, 1),
                              "component_type": ("ssd:Component", 'name="src"', 0),
                              "inout": ("ssd:Connector", 'kind="inout"', 0),
                              "parameter_link": ("ssd:Connection", 'startConnector="k"', 0)}[case]
    line = _line_of(text, needle) + below
    ssp = make_ssp(tmp_path / "bad.ssp", files, FMUS)
    for verb in (["ssp", "import", ssp, "-o", tmp_path / "x.yaml"], ["run", ssp]):
        p = cli(verb)
        assert p.returncode == 2
        msg = one_error_line(p)
        assert msg.startswith(f"error: {ssp}/SystemStructure.ssd:{line}: unsupported SSP element {element}"), msg
    assert not (tmp_path / "x.yaml").exists()


def test_schema_violation_is_located(tmp_path):
    files = _edit(FILES, '<ssd:Connector name="y" kind="output">', '<ssd:Connector name="y" kind="sideways">')
    ssp = make_ssp(tmp_path / "bad.ssp", files, FMUS)
    p = cli(["ssp", "import", ssp, "-o", tmp_path / "x.yaml"])
    assert p.returncode == 2
    msg = one_error_line(p)
    line = _line_of(files["SystemStructure.ssd"], "sideways")
    assert msg.startswith(f"error: {ssp}/SystemStructure.ssd:{line}: does not conform to the SSP 1.0 schema "
                          "SystemStructureDescription.xsd"), msg
    assert "sideways" in msg


def test_connection_against_the_direction_is_located(tmp_path):
    files = _edit(FILES, 'startElement="src" startConnector="y" endElement="stage" endConnector="u"',
                  'startElement="stage" startConnector="u" endElement="src" endConnector="y"')
    ssp = make_ssp(tmp_path / "d.ssp", files, FMUS)
    p = cli(["ssp", "import", ssp, "-o", tmp_path / "x.yaml"])
    assert p.returncode == 2
    line = _line_of(files["SystemStructure.ssd"], 'startElement="stage" startConnector="u"')
    assert one_error_line(p) == (f"error: {ssp}/SystemStructure.ssd:{line}: connection: it starts at system 'stage''s "
                                 "input connector 'u'; a connection starts at an output here")


@pytest.mark.parametrize("old, new, needle, message", [
    ('<ssd:Connector name="real_out" kind="output">', '<ssd:Connector name="real_out" kind="input">', 'name="real_out" kind',
     "component 'demo': connector 'real_out' is an input, but typesdemo.fmu declares 'real_out' with causality 'output'"),
    ('stopTime="0.5"', 'stopTime="-1"', "<ssd:DefaultExperiment",
     "ssd:DefaultExperiment: stopTime (-1.0) must be after startTime (0.0)"),
], ids=["causality", "experiment"])
def test_connector_causality_and_experiment_are_checked(tmp_path, old, new, needle, message):
    files = _edit(FILES, old, new)
    ssp = make_ssp(tmp_path / "c.ssp", files, FMUS)
    p = cli(["ssp", "import", ssp, "-o", tmp_path / "x.yaml"])
    assert p.returncode == 2
    assert one_error_line(p) == f"error: {ssp}/SystemStructure.ssd:{_line_of(files['SystemStructure.ssd'], needle)}: {message}"


def test_bad_parameter_and_unit_are_located(tmp_path):
    files = {**FILES, "resources/src.ssv": FILES["resources/src.ssv"].replace('name="offset"', 'name="ofset"')}
    ssp = make_ssp(tmp_path / "p.ssp", files, FMUS)
    msg = one_error_line(cli(["ssp", "import", ssp, "-o", tmp_path / "x.yaml"]))
    assert msg.startswith(f"error: {ssp}/resources/src.ssv:5: parameter 'ofset': component 'src'"), msg
    files = {**FILES, "resources/src.ssv": FILES["resources/src.ssv"].replace('unit="1/min"', 'unit="1/h"')}
    ssp = make_ssp(tmp_path / "h.ssp", files, FMUS)
    msg = one_error_line(cli(["ssp", "import", ssp, "-o", tmp_path / "x.yaml"]))
    assert msg.startswith(f"error: {ssp}/resources/src.ssv:6: ssv:Real: cannot convert unit '1/h' to '1/s': '1/h' is "
                          "not defined"), msg
    files = _edit(FILES, '<ssc:Unit name="%"><ssc:BaseUnit factor="0.01"/>', '<ssc:Unit name="%"><ssc:BaseUnit m="1"/>')
    ssp = make_ssp(tmp_path / "u.ssp", files, FMUS)
    p = cli(["ssp", "import", ssp, "-o", tmp_path / "x.yaml"])
    assert p.returncode == 2
    line = _line_of(files["SystemStructure.ssd"], 'endElement="stage" endConnector="u"')
    assert one_error_line(p).startswith(f"error: {ssp}/SystemStructure.ssd:{line}: ssd:Connection: cannot convert "
                                        "unit '1' to '%': they measure different quantities")


def test_malformed_archives_exit_2_one_line(tmp_path):
    not_zip = tmp_path / "text.ssp"
    not_zip.write_text("hello")
    no_ssd = tmp_path / "empty.ssp"
    with zipfile.ZipFile(no_ssd, "w") as z:
        z.writestr("readme.txt", "x")
    bad_xml = make_ssp(tmp_path / "xml.ssp", {"SystemStructure.ssd": "<ssd:System"})
    missing_fmu = make_ssp(tmp_path / "nofmu.ssp", FILES)
    src_line = _line_of(NESTED, 'name="src"')
    cases = {not_zip: f"error: {not_zip}: not an SSP archive (a zip file with SystemStructure.ssd): File is not a zip file",
             no_ssd: f"error: {no_ssd}: not an SSP archive: it has no SystemStructure.ssd at its top level (it holds: readme.txt)",
             tmp_path / "nothere.ssp": f"error: {tmp_path / 'nothere.ssp'}: no such SSP file",
             bad_xml: f"error: {bad_xml}/SystemStructure.ssd:1: malformed XML",
             missing_fmu: f"error: {missing_fmu}/SystemStructure.ssd:{src_line}: component 'src': "
                          "source 'resources/tunable.fmu' is not in the archive"}
    for ssp, expected in cases.items():
        for verb in (["ssp", "import", ssp, "-o", tmp_path / "x.yaml"], ["run", ssp], ["validate", ssp]):
            p = cli(verb)
            assert p.returncode == 2, (verb, p.stderr)
            assert one_error_line(p).startswith(expected), (verb, p.stderr)


def test_a_system_named_like_a_block_type_does_not_hide_it(tmp_path):
    ssd_text = FILES["SystemStructure.ssd"].replace('"stage', '"fmu').replace("prefix=\"stage.\"", "prefix=\"fmu.\"")
    ssp = make_ssp(tmp_path / "named.ssp", {**FILES, "SystemStructure.ssd": ssd_text.replace("resources/fmu.ssv", "resources/stage.ssv")}, FMUS)
    p = cli(["ssp", "import", ssp, "-o", tmp_path / "n.yaml"])
    assert p.returncode == 0, p.stderr
    doc = yaml.safe_load((tmp_path / "n.yaml").read_text())
    assert list(doc["subsystems"]) == ["fmu_2"] and doc["blocks"]["fmu"] == {"type": "fmu_2"}
    assert doc["subsystems"]["fmu_2"]["blocks"]["demo"]["type"] == "fmu"
    p = cli(["validate", ssp])
    assert p.returncode == 0 and "ok (3 blocks" in p.stdout, p.stderr


def test_default_step_divides_the_experiment(tmp_path):
    files = _edit(FILES, '<ssd:DefaultExperiment startTime="0" stopTime="0.5"/>',
                  '<ssd:DefaultExperiment startTime="1" stopTime="1.0125"/>')
    ssp = make_ssp(tmp_path / "t.ssp", files, FMUS)
    assert cli(["ssp", "import", ssp, "-o", tmp_path / "t.yaml"]).returncode == 0
    time = yaml.safe_load((tmp_path / "t.yaml").read_text())["time"]
    assert time["start"] == 1.0 and time["stop"] == 1.0125 and time["step"] == pytest.approx(0.0125 / 13, rel=1e-12)
    p = cli(["validate", ssp])
    assert p.returncode == 0 and "13 steps of" in p.stdout, p.stderr
