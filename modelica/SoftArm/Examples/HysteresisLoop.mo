within SoftArm.Examples;
model HysteresisLoop
  "Slow sinusoidal moment: tip angle against elastic moment traces the hysteresis loop"
  parameter SoftArm.Types.Torque uAmplitude = 1.5e-3
    "Amplitude of the sinusoidal bending moment";
  parameter Real f(unit="Hz") = 0.05 "Frequency of the bending moment";
  SoftArm.Plant plant "The segment, at rest at t = 0";
  SoftArm.Types.Torque tau_el = plant.stiffness.tau_el
    "Elastic moment alpha*K*q + (1-alpha)*K*z (plot q against it)";
protected
  constant Real pi = 3.14159265358979323846 "Ratio of circumference to diameter";
equation
  plant.u = uAmplitude*sin(2*pi*f*time);
  plant.tau_ext = 0;
  plant.F_tip_x = 0;
  plant.F_tip_y = 0;
  annotation (
    experiment(StartTime=0, StopTime=60, Tolerance=1e-8, Interval=0.01),
    Documentation(info="<html>
<p>A slow sinusoidal moment, much slower than the segment's natural
frequency, so inertia and damping are small and u is nearly balanced by the
elastic moment:</p>
<pre>  plant.u = uAmplitude*sin(2*pi*f*time),  tau_el = plant.stiffness.tau_el</pre>
<p>Plotting plant.q against tau_el (or u) over the three periods shows the
hysteresis loop of the Bouc-Wen part: on loading and unloading the same
moment gives different angles. With the identified parameters the loop is
thin: |z| stays far below its bound (A/(beta+gamma))^(1/n), where z is nearly
A*q, and the area enclosed per period (the energy dissipated by the Bouc-Wen
element) is about 1.2e-7 J.</p>
</html>"));
end HysteresisLoop;
