<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="tunable"
  guid="{5b0f3c1e-7a21-4d0e-9b61-0bba11000006}"
  description="der(x) = -k x + b with a tunable rate k; y = x + offset"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="tunable" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="tunable" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real unit="s"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="x" valueReference="1" causality="output" variability="continuous" initial="exact"><Real start="1"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="der(x)" valueReference="2" causality="local" variability="continuous" initial="calculated"><Real unit="1/s" derivative="2"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="k" valueReference="3" description="decay rate" causality="parameter" variability="tunable" initial="exact"><Real unit="1/s" start="1"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="b" valueReference="4" description="constant source" causality="parameter" variability="fixed" initial="exact"><Real unit="1/s" start="0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="offset" valueReference="5" description="added to x in y" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="y" valueReference="6" description="x + offset" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="2"/>
      <Unknown index="7" dependencies="2"/>
    </Outputs>
    <Derivatives>
      <Unknown index="3" dependencies="2"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="2 4 5"/>
      <Unknown index="7" dependencies="2 6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
