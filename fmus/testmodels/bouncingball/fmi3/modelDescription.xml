<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="bouncingball"
  instantiationToken="{5b0f3c1e-7a21-4d0e-9b61-0bba11000001}"
  description="A ball dropped from h = 1 m bouncing with restitution e until |v| falls below v_min"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="structured">
  <ModelExchange modelIdentifier="bouncingball" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="bouncingball" canGetAndSetFMUState="true" canSerializeFMUState="true" canHandleVariableCommunicationStepSize="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="bounces"/>
    <Category name="logStatusError" description="errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="h" valueReference="1" description="height of the ball" causality="output" variability="continuous" initial="exact" unit="m" start="1" reinit="true"/>
    <Float64 name="der(h)" valueReference="2" causality="local" variability="continuous" initial="calculated" unit="m/s" derivative="1"/>
    <Float64 name="v" valueReference="3" description="velocity of the ball" causality="output" variability="continuous" initial="exact" unit="m/s" start="0" reinit="true"/>
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated" unit="m/s2" derivative="3"/>
    <Float64 name="g" valueReference="5" description="gravity" causality="parameter" variability="fixed" initial="exact" unit="m/s2" start="9.81"/>
    <Float64 name="e" valueReference="6" description="coefficient of restitution" causality="parameter" variability="tunable" initial="exact" unit="1" start="0.7" min="0" max="1"/>
    <Float64 name="v_min" valueReference="7" description="below this speed after a bounce the ball rests" causality="parameter" variability="fixed" initial="exact" unit="m/s" start="0.1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="1"/>
    <Output valueReference="3" dependencies="3"/>
    <ContinuousStateDerivative valueReference="2" dependencies="3"/>
    <ContinuousStateDerivative valueReference="4" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies="3"/>
    <InitialUnknown valueReference="4" dependencies="5"/>
    <EventIndicator valueReference="1" dependencies="1"/>
  </ModelStructure>
</fmiModelDescription>
