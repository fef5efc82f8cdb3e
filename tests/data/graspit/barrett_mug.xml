<?xml version="1.0" ?>
<world>
	<graspableBody>
		<filename>models/objects/mug.xml</filename>
		<transform>
			<fullTransform>(+0.707107 +0 +0 +0.707107)[+100 +0 +50]</fullTransform>
		</transform>
	</graspableBody>
	<robot>
		<filename>models/robots/Barrett/Barrett.xml</filename>
		<dofValues>+0.5 +1.1 +0 +0 +1.2 +0 +1 +0.9 +0.75 +0 +0 </dofValues>
		<transform>
			<fullTransform>(+0.707107 +0 +0 +0.707107)[+100 +200 +50]</fullTransform>
		</transform>
	</robot>
	<camera>
		<position>+512.727 +11.2119 +92.4714</position>
		<orientation>+0.494626 +0.482173 +0.511852 +0.510746</orientation>
		<focalDistance>+501</focalDistance>
	</camera>
</world>
