"""Analysis of recorded runs without ROS: metrics and statistics, results recomputed from a bag, the HTML report and figures."""
