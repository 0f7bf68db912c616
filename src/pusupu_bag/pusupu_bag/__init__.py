"""ROS-free MCAP bag input/output: the writer, the reader and metadata, repair of a damaged bag."""
