within SoftArm.Types;
type Length = Real(final quantity="Length", final unit="m") "Length [m]"
  annotation (Documentation(info="<html>
<p>Length, a Real with SI unit <code>m</code> and quantity <code>Length</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
