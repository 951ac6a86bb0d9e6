within ;
package SoftArm "Soft manipulator with hysteretic elasticity: plant model for control and co-simulation"
  annotation (
    version="0.1.0",
    Documentation(info="<html>
<p>A model of one pneumatic soft segment with constant curvature and
hysteretic (Bouc-Wen) elasticity, after Dias, Chen, Franco, <i>Observer-Based
Control of Soft Manipulators with Hysteretic Elasticity</i>, Appl. Sci. 2026,
16(8), 3807, eq. 1:</p>
<pre>  dq/dt  = qd
  dqd/dt = (u + tau_ext + J(q)^T*F_tip - alpha*K(q)*q - (1-alpha)*K(q)*z
            - (C(q,qd) + D)*qd - G(q))/M(q)
  dz/dt  = A*qd - beta*|qd|*|z|^(n-1)*z - gamma*qd*|z|^n</pre>
<ul>
<li><code>Plant</code>: the model whose interface the SoftArm FMUs export.</li>
<li><code>Components</code>: segment dynamics, stiffness, Bouc-Wen, tip force.</li>
<li><code>Interfaces</code>: signal connectors; <code>Types</code>: SI types.</li>
<li><code>Examples</code>: step response and hysteresis loop.</li>
</ul>
<p>The library uses nothing but itself (no Modelica Standard Library).</p>
</html>"));
end SoftArm;
