within SoftArm.Types;
type Force = Real(final quantity="Force", final unit="N") "Force [N]"
  annotation (Documentation(info="<html>
<p>Force, a Real with SI unit <code>N</code> and quantity <code>Force</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
