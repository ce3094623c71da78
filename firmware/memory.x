/* STM32F405RG (netduinoplus2, ODrive v3): 1 MiB flash, 128 KiB SRAM (CCM not used). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
