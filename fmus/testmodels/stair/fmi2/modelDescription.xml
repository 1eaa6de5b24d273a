<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="stair"
  guid="{5b0f3c1e-7a21-4d0e-9b61-0bba11000002}"
  description="A counter stepping up by one at t = 1, 2, 3, ... (time events); ME also counts completed integrator steps"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="stair" completedIntegratorStepNotNeeded="false" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="stair" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="time events"/>
    <Category name="logStatusError" description="errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.2"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real unit="s"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="counter" valueReference="1" description="1 + the number of integers passed" causality="output" variability="discrete" initial="exact"><Integer start="1"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="steps" valueReference="2" description="ME: completed integrator steps so far (changes outside events)" causality="output" variability="discrete" initial="exact"><Integer start="0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="event_every" valueReference="3" description="ME: if > 0, every event_every-th completed integrator step asks for an event" causality="parameter" variability="fixed" initial="exact"><Integer start="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="step_events" valueReference="4" description="ME: events asked for by completedIntegratorStep so far" causality="output" variability="discrete" initial="exact"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="5" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
