within SoftArm.Types;
type AngularAcceleration = Real(final quantity="AngularAcceleration", final unit="rad/s2") "Angular acceleration [rad/s2]"
  annotation (Documentation(info="<html>
<p>Angular acceleration, a Real with SI unit <code>rad/s2</code> and quantity <code>AngularAcceleration</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
