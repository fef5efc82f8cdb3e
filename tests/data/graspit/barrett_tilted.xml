<?xml version="1.0" ?>
<world>
    <obstacle>
        <filename>models/obstacles/table.xml</filename>
        <transform>
            <fullTransform>(+1 +0 +0 +0)[-94.0106 -532.444 +200]</fullTransform>
        </transform>
    </obstacle>
    <graspableBody>
        <filename>models/objects/glass.xml</filename>
        <transform>
            <fullTransform>(+0.682159 +0.680408 -0.188618 -0.190073)[-82.1495 +66.4282 -214.414]</fullTransform>
        </transform>
    </graspableBody>
    <robot>
        <filename>models/robots/BarrettBH8_280/BarrettBH8_280.xml</filename>
        <dofValues>+0 +1.11094 +0 +0 +1.16656 +0 +0 +1.17531 +0 +0 </dofValues>
        <transform>
            <fullTransform>(+0.732537 +0.163646 -0.144061 +0.644869)[-88.0642 -163.578 +1100.65]</fullTransform>
        </transform>
    </robot>
</world>
