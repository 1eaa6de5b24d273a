<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="stair"
  instantiationToken="{5b0f3c1e-7a21-4d0e-9b61-0bba11000002}"
  description="A counter stepping up by one at t = 1, 2, 3, ... (time events); ME also counts completed integrator steps"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="flat">
  <ModelExchange modelIdentifier="stair" needsCompletedIntegratorStep="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="stair" canGetAndSetFMUState="true" canSerializeFMUState="true" canHandleVariableCommunicationStepSize="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="time events"/>
    <Category name="logStatusError" description="errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.2"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Int32 name="counter" valueReference="1" description="1 + the number of integers passed" causality="output" variability="discrete" initial="exact" start="1"/>
    <Int32 name="steps" valueReference="2" description="ME: completed integrator steps so far (changes outside events)" causality="output" variability="discrete" initial="exact" start="0"/>
    <Int32 name="event_every" valueReference="3" description="ME: if > 0, every event_every-th completed integrator step asks for an event" causality="parameter" variability="fixed" initial="exact" start="0"/>
    <Int32 name="step_events" valueReference="4" description="ME: events asked for by completedIntegratorStep so far" causality="output" variability="discrete" initial="exact" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
