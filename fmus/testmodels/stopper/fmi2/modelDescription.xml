<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="stopper"
  guid="{5b0f3c1e-7a21-4d0e-9b61-0bba11000003}"
  description="x grows at rate 1 until t_stop, where the FMU stops the simulation (CS: fmi2Discard, fmi2Terminated; ME: a time event with terminateSimulation)"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="stopper" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="stopper" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </CoSimulation>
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
    <!-- 1 --><ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real unit="s"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="x" valueReference="1" description="x' = 1" causality="output" variability="continuous" initial="exact"><Real unit="s" start="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="t_stop" valueReference="2" description="where the FMU stops the simulation" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="1.5"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="der(x)" valueReference="3" causality="local" variability="continuous" initial="calculated"><Real unit="1" derivative="2"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="2"/>
    </Outputs>
    <Derivatives>
      <Unknown index="4" dependencies=""/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="4" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
