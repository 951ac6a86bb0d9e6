<?xml version="1.0" encoding="UTF-8"?>
<!-- Test fixture for the SoftArm FMI runtime (hand-written; see model.c). -->
<fmiModelDescription fmiVersion="3.0" modelName="RuntimeFixture.Oscillator" instantiationToken="{8c4e810f-3df3-4a00-8276-176fa3c9f000}" description="Damped oscillator with an input, to test the FMI runtime" generationTool="hand-written" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="RuntimeFixture" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="true" providesAdjointDerivatives="true"/>
  <CoSimulation modelIdentifier="RuntimeFixture" canHandleVariableCommunicationStepSize="true" hasEventMode="true" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="true" providesAdjointDerivatives="true"/>
  <LogCategories>
    <Category name="logEvents"/>
    <Category name="logStatusWarning"/>
    <Category name="logStatusDiscard"/>
    <Category name="logStatusError"/>
    <Category name="logStatusFatal"/>
    <Category name="logAll"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" tolerance="1e-06"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="time"/>
    <Float64 name="m" valueReference="1" causality="parameter" variability="fixed" start="1" description="mass"/>
    <Float64 name="k" valueReference="2" causality="parameter" variability="fixed" start="4" description="stiffness"/>
    <Float64 name="c" valueReference="3" causality="parameter" variability="fixed" start="0.4" description="damping"/>
    <Float64 name="s0" valueReference="4" causality="parameter" variability="fixed" start="1" description="initial position"/>
    <Float64 name="v0" valueReference="5" causality="parameter" variability="fixed" start="0" description="initial velocity"/>
    <Float64 name="d" valueReference="6" causality="parameter" variability="fixed" start="0.5" description="feedthrough of the input into y_v"/>
    <Boolean name="enableInput" valueReference="7" causality="parameter" variability="fixed" start="true" description="input enabled"/>
    <Int32 name="gain" valueReference="8" causality="parameter" variability="fixed" start="2" description="integer input gain"/>
    <Float64 name="s" valueReference="10" causality="local" variability="continuous" initial="calculated"/>
    <Float64 name="v" valueReference="11" causality="local" variability="continuous" initial="calculated"/>
    <Float64 name="w" valueReference="12" causality="local" variability="continuous" initial="calculated"/>
    <Float64 name="der(s)" valueReference="20" causality="local" variability="continuous" initial="calculated" derivative="10"/>
    <Float64 name="der(v)" valueReference="21" causality="local" variability="continuous" initial="calculated" derivative="11"/>
    <Float64 name="der(w)" valueReference="22" causality="local" variability="continuous" initial="calculated" derivative="12"/>
    <Float64 name="F" valueReference="30" causality="input" variability="continuous" start="0" description="force"/>
    <Float64 name="y_s" valueReference="40" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="y_v" valueReference="41" causality="output" variability="continuous" initial="calculated"/>
    <Int32 name="solver.method" valueReference="50" causality="parameter" variability="fixed" start="1" description="1 = Dormand-Prince 5(4), 2 = RK4 fixed step"/>
    <Float64 name="solver.relTol" valueReference="51" causality="parameter" variability="fixed" start="1e-06" description="relative tolerance"/>
    <Float64 name="solver.absTol" valueReference="52" causality="parameter" variability="fixed" start="1e-09" description="absolute tolerance"/>
    <Float64 name="solver.hInit" valueReference="53" causality="parameter" variability="fixed" start="0" description="initial step size, 0 = automatic"/>
    <Float64 name="solver.hMin" valueReference="54" causality="parameter" variability="fixed" start="0" description="smallest step size"/>
    <Float64 name="solver.hMax" valueReference="55" causality="parameter" variability="fixed" start="0" description="largest step size, 0 = no limit"/>
    <Float64 name="solver.fixedStep" valueReference="56" causality="parameter" variability="fixed" start="0.001" description="RK4 step size"/>
    <Int32 name="solver.maxSteps" valueReference="57" causality="parameter" variability="fixed" start="100000" description="internal steps allowed per doStep"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="40" dependencies="10"/>
    <Output valueReference="41" dependencies="11 30"/>
    <ContinuousStateDerivative valueReference="20" dependencies="11"/>
    <ContinuousStateDerivative valueReference="21" dependencies="10 11 30"/>
    <ContinuousStateDerivative valueReference="22" dependencies=""/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="20"/>
    <InitialUnknown valueReference="21"/>
    <InitialUnknown valueReference="22"/>
    <InitialUnknown valueReference="40"/>
    <InitialUnknown valueReference="41"/>
  </ModelStructure>
</fmiModelDescription>
