within SoftArm.Types;
type Torque = Real(final quantity="Torque", final unit="N.m") "Torque (bending moment) [N.m]"
  annotation (Documentation(info="<html>
<p>Torque (bending moment), a Real with SI unit <code>N.m</code> and quantity <code>Torque</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
