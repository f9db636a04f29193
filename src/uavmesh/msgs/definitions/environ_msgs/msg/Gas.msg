# Concentration reported by one gas sensor.
std_msgs/Header header
uint8 sensor_id
float32 ppm       # parts per million
