within SoftArm.Types;
type Mass = Real(final quantity="Mass", final unit="kg") "Mass [kg]"
  annotation (Documentation(info="<html>
<p>Mass, a Real with SI unit <code>kg</code> and quantity <code>Mass</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
