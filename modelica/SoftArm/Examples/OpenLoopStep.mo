within SoftArm.Examples;
model OpenLoopStep "Open-loop response to a constant bending moment from rest"
  parameter SoftArm.Types.Torque uStep = 1e-3
    "Bending moment applied from t = 0";
  SoftArm.Plant plant "The segment, at rest at t = 0";
equation
  plant.u = uStep;
  plant.tau_ext = 0;
  plant.F_tip_x = 0;
  plant.F_tip_y = 0;
  annotation (
    experiment(StartTime=0, StopTime=20, Tolerance=1e-8, Interval=0.01),
    Documentation(info="<html>
<p>The plant starts at rest (q = qd = z = 0) and the constant moment
u = uStep = 1e-3 N.m acts from t = 0:</p>
<pre>  plant.u = uStep,  plant.tau_ext = plant.F_tip_x = plant.F_tip_y = 0</pre>
<p>With the paper's parameters the tip angle overshoots to about 0.770 rad
and settles at about 0.5532 rad within the 20 s.</p>
</html>"));
end OpenLoopStep;
