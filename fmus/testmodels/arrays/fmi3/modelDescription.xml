<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="arrays"
  instantiationToken="{5b0f3c1e-7a21-4d0e-9b61-0bba11000005}"
  description="The linear system der(x) = A x + B u, y = x, with array states, inputs, parameters and a matrix output"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="structured">
  <ModelExchange modelIdentifier="arrays" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="arrays" canGetAndSetFMUState="true" canSerializeFMUState="true" canHandleVariableCommunicationStepSize="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="x" valueReference="1" description="the state" causality="output" variability="continuous" initial="exact" start="1 0 0">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="der(x)" valueReference="2" causality="local" variability="continuous" initial="calculated" derivative="1">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="u" valueReference="3" causality="input" variability="continuous" start="0 0">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="A" valueReference="4" description="system matrix (row-major)" causality="parameter" variability="fixed" initial="exact" start="-1 1 0 0 -2 1 0 0 -3">
      <Dimension start="3"/>
      <Dimension start="3"/>
    </Float64>
    <Float64 name="B" valueReference="5" description="input matrix (row-major)" causality="parameter" variability="fixed" initial="exact" start="1 0 0 1 1 -1">
      <Dimension start="3"/>
      <Dimension start="2"/>
    </Float64>
    <Float64 name="y" valueReference="6" description="x" causality="output" variability="continuous" initial="calculated">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="M" valueReference="7" description="[[x1, x2], [x3, u1]]" causality="output" variability="continuous" initial="calculated">
      <Dimension start="2"/>
      <Dimension start="2"/>
    </Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="1"/>
    <Output valueReference="6" dependencies="1"/>
    <Output valueReference="7" dependencies="1 3"/>
    <ContinuousStateDerivative valueReference="2" dependencies="1 3"/>
    <InitialUnknown valueReference="2" dependencies="1 3 4 5"/>
    <InitialUnknown valueReference="6" dependencies="1"/>
    <InitialUnknown valueReference="7" dependencies="1 3"/>
  </ModelStructure>
</fmiModelDescription>
