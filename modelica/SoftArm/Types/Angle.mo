within SoftArm.Types;
type Angle = Real(final quantity="Angle", final unit="rad", displayUnit="deg") "Angle [rad]"
  annotation (Documentation(info="<html>
<p>Angle, a Real with SI unit <code>rad</code> and quantity <code>Angle</code>
shown in degrees by tools that honour <code>displayUnit</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
