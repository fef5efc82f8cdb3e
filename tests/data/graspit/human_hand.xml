<?xml version="1.0" ?>
<world>
	<graspableBody>
		<filename>models/objects/mug.xml</filename>
		<transform>
			<fullTransform>(+1 +0 +0 +0)[+0 +0 +0]</fullTransform>
		</transform>
	</graspableBody>
	<robot>
		<filename>models/robots/HumanHand/HumanHand20DOF.xml</filename>
		<dofValues>+0 +0.1 +0.2 +0.3 +0 +0.1 +0.2 +0.3 +0 +0.1 +0.2 +0.3 +0 +0.1 +0.2 +0.3 +0 +0.1 +0.2 +0.3 </dofValues>
		<transform>
			<fullTransform>(+1 +0 +0 +0)[+0 +0 +150]</fullTransform>
		</transform>
	</robot>
</world>
