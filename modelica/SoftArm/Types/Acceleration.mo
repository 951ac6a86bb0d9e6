within SoftArm.Types;
type Acceleration = Real(final quantity="Acceleration", final unit="m/s2") "Acceleration [m/s2]"
  annotation (Documentation(info="<html>
<p>Acceleration, a Real with SI unit <code>m/s2</code> and quantity <code>Acceleration</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
