# Pressure, temperature and relative humidity from one PTH probe.
std_msgs/Header header
uint16 serial        # probe serial number
float32 pressure     # hPa
float32 temperature  # degrees Celsius
float32 humidity     # relative humidity, percent
