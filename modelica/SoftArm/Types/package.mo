within SoftArm;
package Types "SI types used by the library (MSL names, declared locally)"
  annotation (Documentation(info="<html>
<p>Real types with SI <code>unit</code> and <code>quantity</code> attributes,
named as in <code>Modelica.Units.SI</code>. They are declared here so that the
library depends on nothing but itself.</p>
<p>Angles are in rad. The stiffness polynomial K(s) is written in the
dimensionless s = q/(1 rad), so all its coefficients are in N.m/rad; the
Bouc-Wen coefficients are dimensionless for the same reason (z is in rad).</p>
</html>"));
end Types;
