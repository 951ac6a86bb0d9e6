<?xml version="1.0" encoding="UTF-8"?>
<!-- Test fixture for the SoftArm FMI runtime (hand-written; see model.c). -->
<fmiModelDescription fmiVersion="2.0" modelName="RuntimeFixture.Oscillator" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}" description="Damped oscillator with an input, to test the FMI runtime" generationTool="hand-written" variableNamingConvention="structured" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="RuntimeFixture" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"/>
  <CoSimulation modelIdentifier="RuntimeFixture" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"/>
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
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous" description="time"><Real/></ScalarVariable>
    <ScalarVariable name="m" valueReference="1" causality="parameter" variability="fixed" initial="exact" description="mass"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="stiffness"><Real start="4"/></ScalarVariable>
    <ScalarVariable name="c" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="damping"><Real start="0.4"/></ScalarVariable>
    <ScalarVariable name="s0" valueReference="4" causality="parameter" variability="fixed" initial="exact" description="initial position"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="v0" valueReference="5" causality="parameter" variability="fixed" initial="exact" description="initial velocity"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="d" valueReference="6" causality="parameter" variability="fixed" initial="exact" description="feedthrough of the input into y_v"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="enableInput" valueReference="7" causality="parameter" variability="fixed" initial="exact" description="input enabled"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="integer input gain"><Integer start="2"/></ScalarVariable>
    <ScalarVariable name="s" valueReference="10" causality="local" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="v" valueReference="11" causality="local" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="w" valueReference="12" causality="local" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="der(s)" valueReference="20" causality="local" variability="continuous" initial="calculated"><Real derivative="10"/></ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="21" causality="local" variability="continuous" initial="calculated"><Real derivative="11"/></ScalarVariable>
    <ScalarVariable name="der(w)" valueReference="22" causality="local" variability="continuous" initial="calculated"><Real derivative="12"/></ScalarVariable>
    <ScalarVariable name="F" valueReference="30" causality="input" variability="continuous" description="force"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y_s" valueReference="40" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="y_v" valueReference="41" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="solver.method" valueReference="50" causality="parameter" variability="fixed" initial="exact" description="1 = Dormand-Prince 5(4), 2 = RK4 fixed step"><Integer start="1"/></ScalarVariable>
    <ScalarVariable name="solver.relTol" valueReference="51" causality="parameter" variability="fixed" initial="exact" description="relative tolerance"><Real start="1e-06"/></ScalarVariable>
    <ScalarVariable name="solver.absTol" valueReference="52" causality="parameter" variability="fixed" initial="exact" description="absolute tolerance"><Real start="1e-09"/></ScalarVariable>
    <ScalarVariable name="solver.hInit" valueReference="53" causality="parameter" variability="fixed" initial="exact" description="initial step size, 0 = automatic"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="solver.hMin" valueReference="54" causality="parameter" variability="fixed" initial="exact" description="smallest step size"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="solver.hMax" valueReference="55" causality="parameter" variability="fixed" initial="exact" description="largest step size, 0 = no limit"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="solver.fixedStep" valueReference="56" causality="parameter" variability="fixed" initial="exact" description="RK4 step size"><Real start="0.001"/></ScalarVariable>
    <ScalarVariable name="solver.maxSteps" valueReference="57" causality="parameter" variability="fixed" initial="exact" description="internal steps allowed per doStep"><Integer start="100000"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="17" dependencies="10"/>
      <Unknown index="18" dependencies="11 16"/>
    </Outputs>
    <Derivatives>
      <Unknown index="13" dependencies="11"/>
      <Unknown index="14" dependencies="10 11 16"/>
      <Unknown index="15" dependencies=""/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
