<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="typesdemo"
  guid="{5b0f3c1e-7a21-4d0e-9b61-0bba11000004}"
  description="One input and one output of every FMI 2 type (Real continuous and discrete, Integer, Boolean, Enumeration, String) and one state"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="typesdemo" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="typesdemo" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="tm_core.c"/>
      <File name="tm_fmi2.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Mode">
      <Enumeration>
        <Item name="Off" value="1"/>
        <Item name="Slow" value="2"/>
        <Item name="Fast" value="3"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real unit="s"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="real_in" valueReference="1" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="real_discrete_in" valueReference="2" causality="input" variability="discrete"><Real start="0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="int_in" valueReference="3" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="bool_in" valueReference="4" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="enum_in" valueReference="5" causality="input" variability="discrete"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="real_out" valueReference="6" description="real_in + real_discrete_in" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="int_out" valueReference="7" description="2 int_in" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="bool_out" valueReference="8" description="not bool_in" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="enum_out" valueReference="9" description="enum_in" causality="output" variability="discrete" initial="calculated"><Enumeration declaredType="Mode"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="x" valueReference="10" description="the integral of real_in" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="der(x)" valueReference="11" causality="local" variability="continuous" initial="calculated"><Real derivative="11"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="label" valueReference="12" causality="parameter" variability="fixed" initial="exact"><String start="quadform"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="label_out" valueReference="13" description="label" causality="output" variability="discrete" initial="calculated"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="7" dependencies="2 3"/>
      <Unknown index="8" dependencies="4"/>
      <Unknown index="9" dependencies="5"/>
      <Unknown index="10" dependencies="6"/>
      <Unknown index="11" dependencies="11"/>
      <Unknown index="14" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="12" dependencies="2"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="7" dependencies="2 3"/>
      <Unknown index="8" dependencies="4"/>
      <Unknown index="9" dependencies="5"/>
      <Unknown index="10" dependencies="6"/>
      <Unknown index="12" dependencies="2"/>
      <Unknown index="14" dependencies="13"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
