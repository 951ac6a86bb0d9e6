within SoftArm;
package Interfaces "Signal connectors"
  annotation (Documentation(info="<html>
<p>Causal signal connectors in the style of <code>Modelica.Blocks.Interfaces</code>:
short connector classes <code>RealInput</code> and <code>RealOutput</code>,
coupled with <code>connect()</code>. A connector component may be declared
with a modifier giving its unit, e.g. <code>RealInput u(unit=\"N.m\")</code>.</p>
</html>"));
end Interfaces;
