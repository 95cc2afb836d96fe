"""stewart_ros: the ROS contract every node and tool of the stewart suite shares.

``names`` (topic/service/frame names, importable without rclpy), ``topics`` (the same plus QoS
profiles and the topic table), ``convert`` (message objects <-> numpy), ``wire`` (CDR bytes
<-> numpy, the per-step hot path of both engines), ``params`` (table-driven node parameters),
``node`` (the one ``main()``), ``lockstep`` (start gate, stall reports). No physics.
"""
