<?xml version="1.0" encoding="UTF-8"?>
<!-- Buildings around the default intersection, as SUMO polygons (netedit / polyconvert write
     the same): an L, a pentagon, a plain rectangle and a U open to the west. Use with the
     override world.buildings=intersection/buildings.poly.xml; heights from the height param. -->
<additional>
    <poly id="l_block" type="building" color="200,180,160" fill="1" layer="-1" shape="14.00,14.00 40.00,14.00 40.00,24.00 24.00,24.00 24.00,40.00 14.00,40.00 14.00,14.00">
        <param key="height" value="18"/>
    </poly>
    <poly id="pentagon" type="building" color="190,190,200" fill="1" layer="-1" shape="-14.00,16.00 -15.00,32.00 -26.00,38.00 -38.00,26.00 -30.00,14.00">
        <param key="height" value="12"/>
    </poly>
    <poly id="rectangle" type="building" color="170,170,170" fill="1" layer="-1" shape="-14.00,-14.00 -34.00,-14.00 -34.00,-30.00 -14.00,-30.00">
        <param key="height" value="9"/>
    </poly>
    <poly id="u_block" type="building.commercial" color="210,200,170" fill="1" layer="-1" shape="16.00,-16.00 40.00,-16.00 40.00,-40.00 16.00,-40.00 16.00,-32.00 28.00,-32.00 28.00,-24.00 16.00,-24.00">
        <param key="height" value="22"/>
    </poly>
    <poly id="lawn" type="grass" color="0,200,0" fill="1" layer="-2" shape="-60.00,60.00 -50.00,60.00 -50.00,50.00"/>
</additional>
