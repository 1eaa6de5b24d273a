<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="bouncingball"
  guid="{5b0f3c1e-7a21-4d0e-9b61-0bba11000001}"
  description="A ball dropped from h = 1 m bouncing with restitution e until |v| falls below v_min"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="structured"
  numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="bouncingball" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="bouncingball" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </CoSimulation>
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
    <!-- 1 --><ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real unit="s"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="h" valueReference="1" description="height of the ball" causality="output" variability="continuous" initial="exact"><Real unit="m" start="1" reinit="true"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="der(h)" valueReference="2" causality="local" variability="continuous" initial="calculated"><Real unit="m/s" derivative="2"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="v" valueReference="3" description="velocity of the ball" causality="output" variability="continuous" initial="exact"><Real unit="m/s" start="0" reinit="true"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated"><Real unit="m/s2" derivative="4"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="g" valueReference="5" description="gravity" causality="parameter" variability="fixed" initial="exact"><Real unit="m/s2" start="9.81"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="e" valueReference="6" description="coefficient of restitution" causality="parameter" variability="tunable" initial="exact"><Real unit="1" start="0.7" min="0" max="1"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="v_min" valueReference="7" description="below this speed after a bounce the ball rests" causality="parameter" variability="fixed" initial="exact"><Real unit="m/s" start="0.1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="2"/>
      <Unknown index="4" dependencies="4"/>
    </Outputs>
    <Derivatives>
      <Unknown index="3" dependencies="4"/>
      <Unknown index="5" dependencies=""/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="4"/>
      <Unknown index="5" dependencies="6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
