within SoftArm.Types;
type RotationalSpringConstant = Real(final quantity="RotationalSpringConstant", final unit="N.m/rad") "Rotational spring constant (bending stiffness) [N.m/rad]"
  annotation (Documentation(info="<html>
<p>Rotational spring constant (bending stiffness), a Real with SI unit <code>N.m/rad</code> and quantity <code>RotationalSpringConstant</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
