<?xml version="1.0" encoding="UTF-8"?>
<!-- Vehicle types shared by the scenarios. Sizes in metres; guiShape picks the mesh family. -->
<additional>
    <vType id="cav" vClass="passenger" length="4.6" width="1.85" height="1.5" guiShape="passenger" sigma="0" color="0,0.6,1"/>
    <vTypeDistribution id="mix">
        <vType id="car" vClass="passenger" length="4.5" width="1.8" height="1.5" guiShape="passenger" probability="0.75"/>
        <vType id="van" vClass="delivery" length="5.2" width="2.0" height="2.3" guiShape="delivery" probability="0.15"/>
        <vType id="bus" vClass="bus" length="9.0" width="2.4" height="3.0" guiShape="bus" probability="0.10"/>
    </vTypeDistribution>
</additional>
