<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="typesdemo"
  instantiationToken="{5b0f3c1e-7a21-4d0e-9b61-0bba11000004}"
  description="One input and one output of many FMI 3 types (Float64 continuous and discrete, Float32, Int32, Int64, UInt8, Boolean, Enumeration, String) and one state"
  generationTool="quadform test models (hand-written)"
  variableNamingConvention="flat">
  <ModelExchange modelIdentifier="typesdemo" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="typesdemo" canGetAndSetFMUState="true" canSerializeFMUState="true" canHandleVariableCommunicationStepSize="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Mode">
      <Item name="Off" value="1"/>
      <Item name="Slow" value="2"/>
      <Item name="Fast" value="3"/>
    </EnumerationType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="real_in" valueReference="1" causality="input" variability="continuous" start="0"/>
    <Float64 name="real_discrete_in" valueReference="2" causality="input" variability="discrete" start="0"/>
    <Int32 name="int_in" valueReference="3" causality="input" variability="discrete" start="0"/>
    <Boolean name="bool_in" valueReference="4" causality="input" variability="discrete" start="false"/>
    <Enumeration name="enum_in" valueReference="5" declaredType="Mode" causality="input" variability="discrete" start="1"/>
    <Float64 name="real_out" valueReference="6" description="real_in + real_discrete_in" causality="output" variability="continuous" initial="calculated"/>
    <Int32 name="int_out" valueReference="7" description="2 int_in" causality="output" variability="discrete" initial="calculated"/>
    <Boolean name="bool_out" valueReference="8" description="not bool_in" causality="output" variability="discrete" initial="calculated"/>
    <Enumeration name="enum_out" valueReference="9" declaredType="Mode" description="enum_in" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="x" valueReference="10" description="the integral of real_in" causality="output" variability="continuous" initial="exact" start="0"/>
    <Float64 name="der(x)" valueReference="11" causality="local" variability="continuous" initial="calculated" derivative="10"/>
    <String name="label" valueReference="12" causality="parameter" variability="fixed" initial="exact"><Start value="quadform"/></String>
    <String name="label_out" valueReference="13" description="label" causality="output" variability="discrete" initial="calculated"/>
    <Float32 name="f32_in" valueReference="14" causality="input" variability="continuous" start="0"/>
    <UInt8 name="u8_in" valueReference="15" causality="input" variability="discrete" start="0"/>
    <Int64 name="i64_in" valueReference="16" causality="input" variability="discrete" start="0"/>
    <Float32 name="f32_out" valueReference="17" description="2 f32_in in Float32 arithmetic" causality="output" variability="continuous" initial="calculated"/>
    <UInt8 name="u8_out" valueReference="18" description="u8_in + 1, wrapping at 256" causality="output" variability="discrete" initial="calculated"/>
    <Int64 name="i64_out" valueReference="19" description="i64_in - 1" causality="output" variability="discrete" initial="calculated"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="6" dependencies="1 2"/>
    <Output valueReference="7" dependencies="3"/>
    <Output valueReference="8" dependencies="4"/>
    <Output valueReference="9" dependencies="5"/>
    <Output valueReference="10" dependencies="10"/>
    <Output valueReference="13" dependencies=""/>
    <Output valueReference="17" dependencies="14"/>
    <Output valueReference="18" dependencies="15"/>
    <Output valueReference="19" dependencies="16"/>
    <ContinuousStateDerivative valueReference="11" dependencies="1"/>
    <InitialUnknown valueReference="6" dependencies="1 2"/>
    <InitialUnknown valueReference="7" dependencies="3"/>
    <InitialUnknown valueReference="8" dependencies="4"/>
    <InitialUnknown valueReference="9" dependencies="5"/>
    <InitialUnknown valueReference="11" dependencies="1"/>
    <InitialUnknown valueReference="13" dependencies="12"/>
    <InitialUnknown valueReference="17" dependencies="14"/>
    <InitialUnknown valueReference="18" dependencies="15"/>
    <InitialUnknown valueReference="19" dependencies="16"/>
  </ModelStructure>
</fmiModelDescription>
