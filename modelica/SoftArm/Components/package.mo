within SoftArm;
package Components "Blocks of the constant-curvature segment model"
  annotation (Documentation(info="<html>
<p>The parts of the one-segment model (paper eq. 1), each a block with signal
connectors from <code>SoftArm.Interfaces</code>:</p>
<ul>
<li><code>CurvedSegment</code>: inertia M(q), Coriolis/centrifugal term
C(q,qd) = 0.5*M'(q)*qd, gravity G(q) and damping D; integrates q and qd.</li>
<li><code>HystereticStiffness</code>: elastic moment
alpha*K(q)*q + (1-alpha)*K(q)*z with the stiffness polynomial K.</li>
<li><code>BoucWen</code>: the hysteresis state z.</li>
<li><code>TipForceJacobian</code>: moment J(q)^T*F of an in-plane tip force.</li>
</ul>
</html>"));
end Components;
