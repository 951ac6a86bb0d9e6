within SoftArm.Types;
type DimensionlessRatio = Real(final unit="1") "Dimensionless ratio [1]"
  annotation (Documentation(info="<html>
<p>Dimensionless ratio, a Real with SI unit <code>1</code>
(MSL naming, declared locally so the library needs nothing but itself).</p>
</html>"));
