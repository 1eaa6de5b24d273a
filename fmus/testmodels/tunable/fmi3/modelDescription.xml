<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="tunable"
  instantiationToken="{5b0f3c1e-7a21-4d0e-9b61-0bba11000006}"
  description="der(x) = -k x + b with a tunable rate k; y = x + offset"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="flat">
  <ModelExchange modelIdentifier="tunable" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="tunable" canGetAndSetFMUState="true" canSerializeFMUState="true" canHandleVariableCommunicationStepSize="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="x" valueReference="1" causality="output" variability="continuous" initial="exact" start="1"/>
    <Float64 name="der(x)" valueReference="2" causality="local" variability="continuous" initial="calculated" unit="1/s" derivative="1"/>
    <Float64 name="k" valueReference="3" description="decay rate" causality="parameter" variability="tunable" initial="exact" unit="1/s" start="1"/>
    <Float64 name="b" valueReference="4" description="constant source" causality="parameter" variability="fixed" initial="exact" unit="1/s" start="0"/>
    <Float64 name="offset" valueReference="5" description="added to x in y" causality="parameter" variability="fixed" initial="exact" start="0"/>
    <Float64 name="y" valueReference="6" description="x + offset" causality="output" variability="continuous" initial="calculated"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="1"/>
    <Output valueReference="6" dependencies="1"/>
    <ContinuousStateDerivative valueReference="2" dependencies="1"/>
    <InitialUnknown valueReference="2" dependencies="1 3 4"/>
    <InitialUnknown valueReference="6" dependencies="1 5"/>
  </ModelStructure>
</fmiModelDescription>
