within SoftArm.Types;
type RotationalDampingConstant = Real(final quantity="RotationalDampingConstant", final unit="N.m.s/rad") "Rotational damping constant [N.m.s/rad]"
  annotation (Documentation(info="<html>
<p>Rotational damping constant, a Real with SI unit <code>N.m.s/rad</code> and quantity <code>RotationalDampingConstant</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
