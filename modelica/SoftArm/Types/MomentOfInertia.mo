within SoftArm.Types;
type MomentOfInertia = Real(final quantity="MomentOfInertia", final unit="kg.m2") "Moment of inertia [kg.m2]"
  annotation (Documentation(info="<html>
<p>Moment of inertia, a Real with SI unit <code>kg.m2</code> and quantity <code>MomentOfInertia</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
