within SoftArm;
package Examples "Example simulations of the plant"
  annotation (Documentation(info="<html>
<p>Open-loop simulations of <code>SoftArm.Plant</code>. Inputs are set by
equations in the example, so the examples have no inputs of their own.</p>
<ul>
<li><code>OpenLoopStep</code>: constant moment from rest, the step response.</li>
<li><code>HysteresisLoop</code>: slow sinusoidal moment; plot q against the
elastic moment to see the loop.</li>
</ul>
</html>"));
end Examples;
