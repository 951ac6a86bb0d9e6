within SoftArm.Types;
type AngularVelocity = Real(final quantity="AngularVelocity", final unit="rad/s") "Angular velocity [rad/s]"
  annotation (Documentation(info="<html>
<p>Angular velocity, a Real with SI unit <code>rad/s</code> and quantity <code>AngularVelocity</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
