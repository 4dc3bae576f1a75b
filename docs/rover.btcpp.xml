<?xml version="1.0" encoding="UTF-8"?>
<!-- The network for spec `rover`, exported by ranc for BehaviorTree.CPP v4 (docs/interop.md).
     Blackboard: one integer entry per sensor (bool 0/1; real: -1, 0, 1 for -, 0, +; integers as they are):
       goal_heading: -=-1 0=0 +=1
       goal_dist: 0=0 +=1
       obj_heading: -=-1 0=0 +=1
       obj_dist: 0=0 +=1
       touch: 0=0 1=1 2=2 3=3 4=4 5=5 6=6 7=7 8=8
       carrying: false=0 true=1
       path_clear: false=0 true=1
       map_updated: false=0 true=1
     Register one stateful action node per action; it runs until halted. -->
<root BTCPP_format="4" main_tree_to_execute="rover">
  <BehaviorTree ID="rover">
    <ReactiveFallback name="rover network">
      <ScriptCondition name="goal: goal_dist = 0 &amp; obj_dist = 0 &amp; carrying" code="(goal_dist == 0 &amp;&amp; obj_dist == 0 &amp;&amp; carrying == 1)"/>
      <ReactiveSequence name="1. move_backward(touch = 0)">
        <ScriptCondition name="when touch in 1..4" code="(touch &gt;= 1 &amp;&amp; touch &lt;= 4)"/>
        <ScriptCondition name="until touch = 0" code="!(touch == 0)"/>
        <move_backward name="move_backward"/>
      </ReactiveSequence>
      <ReactiveSequence name="2. move_forward(touch = 0)">
        <ScriptCondition name="when touch &gt;= 5" code="touch &gt;= 5"/>
        <ScriptCondition name="until touch = 0" code="!(touch == 0)"/>
        <move_forward name="move_forward"/>
      </ReactiveSequence>
      <ReactiveSequence name="3. write_obstacle(map_updated)">
        <ScriptCondition name="when touch = 0" code="touch == 0"/>
        <ScriptCondition name="until map_updated" code="!(map_updated == 1)"/>
        <write_obstacle name="write_obstacle"/>
      </ReactiveSequence>
      <ReactiveSequence name="4. plan_path(path_clear)">
        <ScriptCondition name="when map_updated" code="map_updated == 1"/>
        <ScriptCondition name="until path_clear" code="!(path_clear == 1)"/>
        <plan_path name="plan_path"/>
      </ReactiveSequence>
      <ReactiveSequence name="5. pick_up(carrying)">
        <ScriptCondition name="when obj_dist = 0" code="obj_dist == 0"/>
        <ScriptCondition name="until carrying" code="!(carrying == 1)"/>
        <pick_up name="pick_up"/>
      </ReactiveSequence>
      <ReactiveSequence name="6. turn_right(obj_heading = 0)">
        <ScriptCondition name="when !carrying &amp; obj_heading &gt; 0" code="(!(carrying == 1) &amp;&amp; obj_heading == 1)"/>
        <ScriptCondition name="until obj_heading = 0" code="!(obj_heading == 0)"/>
        <turn_right name="turn_right"/>
      </ReactiveSequence>
      <ReactiveSequence name="7. turn_left(obj_heading = 0)">
        <ScriptCondition name="when !carrying &amp; obj_heading &lt; 0" code="(!(carrying == 1) &amp;&amp; obj_heading == (-1))"/>
        <ScriptCondition name="until obj_heading = 0" code="!(obj_heading == 0)"/>
        <turn_left name="turn_left"/>
      </ReactiveSequence>
      <ReactiveSequence name="8. move_forward(obj_dist = 0)">
        <ScriptCondition name="when !carrying &amp; obj_heading = 0" code="(!(carrying == 1) &amp;&amp; obj_heading == 0)"/>
        <ScriptCondition name="until obj_dist = 0" code="!(obj_dist == 0)"/>
        <move_forward name="move_forward"/>
      </ReactiveSequence>
      <ReactiveSequence name="9. turn_right(goal_heading = 0)">
        <ScriptCondition name="when carrying &amp; goal_heading &gt; 0" code="(carrying == 1 &amp;&amp; goal_heading == 1)"/>
        <ScriptCondition name="until goal_heading = 0" code="!(goal_heading == 0)"/>
        <turn_right name="turn_right"/>
      </ReactiveSequence>
      <ReactiveSequence name="10. turn_left(goal_heading = 0)">
        <ScriptCondition name="when carrying &amp; goal_heading &lt; 0" code="(carrying == 1 &amp;&amp; goal_heading == (-1))"/>
        <ScriptCondition name="until goal_heading = 0" code="!(goal_heading == 0)"/>
        <turn_left name="turn_left"/>
      </ReactiveSequence>
      <ReactiveSequence name="11. move_forward(goal_dist = 0)">
        <ScriptCondition name="when carrying &amp; goal_heading = 0" code="(carrying == 1 &amp;&amp; goal_heading == 0)"/>
        <ScriptCondition name="until goal_dist = 0" code="!(goal_dist == 0)"/>
        <move_forward name="move_forward"/>
      </ReactiveSequence>
    </ReactiveFallback>
  </BehaviorTree>
  <TreeNodesModel>
    <Action ID="turn_right"/>
    <Action ID="turn_left"/>
    <Action ID="move_forward"/>
    <Action ID="move_backward"/>
    <Action ID="pick_up"/>
    <Action ID="write_obstacle"/>
    <Action ID="plan_path"/>
  </TreeNodesModel>
</root>
