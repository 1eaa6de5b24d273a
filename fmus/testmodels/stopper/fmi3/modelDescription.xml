<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="stopper"
  instantiationToken="{5b0f3c1e-7a21-4d0e-9b61-0bba11000003}"
  description="x grows at rate 1 until t_stop, where the FMU stops the simulation (CS: terminateSimulation, early return; ME: a time event with terminateSimulation)"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="flat">
  <ModelExchange modelIdentifier="stopper" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="stopper" canGetAndSetFMUState="true" canSerializeFMUState="true" canHandleVariableCommunicationStepSize="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="the stop"/>
    <Category name="logStatusError" description="errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="x" valueReference="1" description="x' = 1" causality="output" variability="continuous" initial="exact" unit="s" start="0"/>
    <Float64 name="t_stop" valueReference="2" description="where the FMU stops the simulation" causality="parameter" variability="fixed" initial="exact" unit="s" start="1.5"/>
    <Float64 name="der(x)" valueReference="3" causality="local" variability="continuous" initial="calculated" unit="1" derivative="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="1"/>
    <ContinuousStateDerivative valueReference="3" dependencies=""/>
    <InitialUnknown valueReference="3" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
